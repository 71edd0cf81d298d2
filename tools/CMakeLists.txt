# tools: the offline `scape` tool. Depends on core, render and proto.
add_executable(scape scape_main.cc synth_command.cc fit_command.cc)
target_link_libraries(scape PRIVATE scape_capture scape_learn scape_databases scape_render scape_proto
  scape_fit_flags CLI11::CLI11 nlohmann_json::nlohmann_json
  absl::time)
