add_executable(synthesis_bench synthesis_bench.cc)
target_link_libraries(synthesis_bench PRIVATE scape_databases benchmark::benchmark)
add_executable(render_bench render_bench.cc)
target_link_libraries(render_bench PRIVATE scape_fit scape_databases scape_render benchmark::benchmark)
# Frames per second through scaped against in-process fitting, 1 and 4 streams.
add_executable(daemon_bench daemon_bench.cc)
target_link_libraries(daemon_bench PRIVATE scape_server scape_capture scape_databases CLI11::CLI11 nlohmann_json::nlohmann_json)
