add_executable(synthesis_bench synthesis_bench.cc)
target_link_libraries(synthesis_bench PRIVATE scape_databases benchmark::benchmark)
add_executable(render_bench render_bench.cc)
target_link_libraries(render_bench PRIVATE scape_fit scape_databases scape_render benchmark::benchmark)
# Frames per second through scaped against in-process fitting, 1 and 4 streams.
add_executable(daemon_bench daemon_bench.cc)
target_link_libraries(daemon_bench PRIVATE scape_bench_workload scape_server scape_capture scape_databases CLI11::CLI11 nlohmann_json::nlohmann_json)
# The synthetic frames the daemon benchmarks share.
add_library(scape_bench_workload STATIC bench_workload.cc)
target_include_directories(scape_bench_workload PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(scape_bench_workload PUBLIC scape_capture scape_databases scape_raster scape_proto
  scape_service_proto)
# Several scaped processes through scape-client: failover, scaling over pinned replicas, soak.
add_executable(cluster_bench cluster_bench.cc)
target_link_libraries(cluster_bench PRIVATE scape_bench_workload scape_client scape_server CLI11::CLI11
  nlohmann_json::nlohmann_json)
target_compile_definitions(cluster_bench PRIVATE SCAPED_PATH="$<TARGET_FILE:scaped>")
add_dependencies(cluster_bench scaped)
