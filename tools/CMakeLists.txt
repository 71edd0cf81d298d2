# tools: the offline `scape` tool. Depends on core and proto (render once it exists).
add_executable(scape scape_main.cc)
target_link_libraries(scape PRIVATE scape_core scape_proto CLI11::CLI11 nlohmann_json::nlohmann_json
  absl::time)
