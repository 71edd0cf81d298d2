add_executable(synthesis_bench synthesis_bench.cc)
target_link_libraries(synthesis_bench PRIVATE scape_core benchmark::benchmark)
add_executable(render_bench render_bench.cc)
target_link_libraries(render_bench PRIVATE scape_core scape_render benchmark::benchmark)
# Frames per second through scaped against in-process fitting, 1 and 4 streams (issue 6 §7).
add_executable(daemon_bench daemon_bench.cc)
target_link_libraries(daemon_bench PRIVATE scape_server CLI11::CLI11 nlohmann_json::nlohmann_json)
