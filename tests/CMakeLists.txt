function(scape_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE scape_core scape_proto GTest::gtest_main GTest::gmock)
  # Tests that read ../shared (MakeHuman, the real capture) find it here unless SCAPE_SHARED_DIR is set.
  target_compile_definitions(${name} PRIVATE SCAPE_SHARED_DIR="${PROJECT_SOURCE_DIR}/../shared")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60)
endfunction()

scape_test(geometry_test core/mesh_io_test.cc core/mesh_ops_test.cc core/implicit_mesh_test.cc
  core/remesh_test.cc core/level_of_detail_test.cc)
scape_test(body_test core/skeleton_test.cc core/synthesizer_test.cc core/scape_model_test.cc)
scape_test(databases_test core/database_test.cc core/makehuman_test.cc core/procedural_body_test.cc)
scape_test(learn_test core/scape_learner_test.cc)
scape_test(fit_test core/camera_test.cc core/cpu_rasterizer_test.cc core/silhouette_test.cc
  core/capture_test.cc core/hypothesis_evaluator_test.cc
  core/annealed_search_test.cc core/body_fitter_test.cc core/mesh_registration_test.cc)
scape_test(measure_test core/measurements_test.cc core/bvh_test.cc)
scape_test(sequence_test core/sequence_fitter_test.cc)
scape_test(kinematic_jumps_test core/kinematic_jumps_test.cc)
scape_test(util_test core/worker_pool_test.cc)
scape_test(render_test render/osmesa_renderer_test.cc)
target_link_libraries(render_test PRIVATE scape_render)
scape_test(proto_test proto/model_io_test.cc)

add_test(NAME layering COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/layering/check_layering.sh ${PROJECT_SOURCE_DIR})
add_test(NAME scape_cli COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/tools/scape_cli_test.sh $<TARGET_FILE:scape>)
add_test(NAME synth_cli COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/tools/synth_cli_test.sh $<TARGET_FILE:scape>)
add_test(NAME fit_cli COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/tools/fit_cli_test.sh $<TARGET_FILE:scape>)
add_subdirectory(server)
