add_executable(synthesis_bench synthesis_bench.cc)
target_link_libraries(synthesis_bench PRIVATE scape_core benchmark::benchmark)
add_executable(render_bench render_bench.cc)
target_link_libraries(render_bench PRIVATE scape_core scape_render benchmark::benchmark)
