# Tests mirror the source folders: tests/<module>/ for core/<module>/, render/, proto/, server/ and
# tools/. Every test carries one ctest label:
#   unit         one module on synthetic data, seconds (ctest -L unit runs in well under a minute)
#   integration  several modules or a real process end to end (fits, the daemon, the CLIs)
#   data         reads ../shared (MakeHuman, the real capture); skips with a message when it is absent
#   slow         integration tests of a minute or more on 2 cores
# The gtest names of the data tests; everything else in an executable gets the executable's label.
set(SCAPE_DATA_TESTS "MakeHumanTest.*:*ThuWd*:*.MakeHuman*")

# scape_test(NAME <exe> LABEL <label> SRCS <files> [LINK <libs>])
function(scape_test)
  cmake_parse_arguments(ARG "" "NAME;LABEL" "SRCS;LINK" ${ARGN})
  add_executable(${ARG_NAME} ${ARG_SRCS})
  target_link_libraries(${ARG_NAME} PRIVATE ${ARG_LINK} GTest::gtest_main GTest::gmock)
  target_include_directories(${ARG_NAME} PRIVATE ${PROJECT_SOURCE_DIR})
  # Tests that read ../shared (MakeHuman, the real capture) find it here unless SCAPE_SHARED_DIR is set.
  target_compile_definitions(${ARG_NAME} PRIVATE SCAPE_SHARED_DIR="${PROJECT_SOURCE_DIR}/../shared")
  gtest_discover_tests(${ARG_NAME} DISCOVERY_TIMEOUT 60 TEST_FILTER "-${SCAPE_DATA_TESTS}"
                       PROPERTIES LABELS ${ARG_LABEL})
  gtest_discover_tests(${ARG_NAME} DISCOVERY_TIMEOUT 60 TEST_FILTER "${SCAPE_DATA_TESTS}"
                       PROPERTIES LABELS data)
endfunction()

# scape_script_test(NAME <name> LABEL <label> COMMAND <command...>)
function(scape_script_test)
  cmake_parse_arguments(ARG "" "NAME;LABEL" "COMMAND" ${ARGN})
  add_test(NAME ${ARG_NAME} COMMAND ${ARG_COMMAND})
  set_tests_properties(${ARG_NAME} PROPERTIES LABELS ${ARG_LABEL})
endfunction()

scape_test(NAME util_test LABEL unit SRCS util/fork_join_team_test.cc util/json_test.cc
  util/progress_test.cc
  LINK scape_util)
scape_test(NAME geometry_test LABEL unit
  SRCS geometry/mesh_io_test.cc geometry/mesh_ops_test.cc geometry/implicit_mesh_test.cc
       geometry/remesh_test.cc geometry/level_of_detail_test.cc geometry/rigid3_test.cc
  LINK scape_geometry scape_databases)
scape_test(NAME camera_test LABEL unit SRCS camera/camera_test.cc LINK scape_camera scape_body opencv_imgcodecs)
scape_test(NAME raster_test LABEL unit SRCS raster/cpu_rasterizer_test.cc
  LINK scape_raster scape_databases)
scape_test(NAME silhouette_test LABEL unit SRCS silhouette/silhouette_test.cc LINK scape_silhouette scape_body)
scape_test(NAME register_test LABEL unit
  SRCS register/nonrigid_registration_test.cc register/scan_registration_test.cc
       register/consensus_registration_test.cc register/hole_filling_test.cc
  LINK scape_register scape_learn scape_databases)
scape_test(NAME body_test LABEL unit
  SRCS body/bvh_test.cc body/skeleton_test.cc body/human_skeleton_test.cc body/synthesizer_test.cc
       body/scape_model_test.cc
  LINK scape_body scape_databases)
scape_test(NAME analysis_test LABEL unit
  SRCS analysis/analysis_test.cc analysis/makehuman_reconstruction_test.cc
    analysis/shape_analysis_test.cc
  LINK scape_analysis scape_databases)
scape_test(NAME measure_test LABEL unit SRCS measure/measurements_test.cc
  measure/shape_controls_test.cc
  LINK scape_measure scape_databases scape_learn)
scape_test(NAME databases_test LABEL unit
  SRCS databases/database_test.cc databases/makehuman_test.cc databases/procedural_body_test.cc
  LINK scape_databases)
scape_test(NAME learn_test LABEL unit SRCS learn/scape_learner_test.cc LINK scape_learn)
scape_test(NAME fit_test LABEL unit
  SRCS fit/hypothesis_evaluator_test.cc fit/annealed_search_test.cc fit/body_fitter_test.cc
       fit/contour_fit_test.cc fit/mesh_registration_test.cc fit/kinematic_jumps_test.cc
  LINK scape_fit scape_databases)
scape_test(NAME sequence_test LABEL integration SRCS fit/sequence_fitter_test.cc
  LINK scape_fit scape_capture scape_databases)
scape_test(NAME synth_test LABEL unit SRCS synth/noise_test.cc synth/motion_test.cc LINK scape_synth)
scape_test(NAME capture_test LABEL unit
  SRCS capture/capture_test.cc capture/capture_import_test.cc capture/fit_json_test.cc
       capture/fit_output_test.cc
  LINK scape_capture scape_databases)
scape_test(NAME render_test LABEL unit SRCS render/osmesa_renderer_test.cc
  LINK scape_render scape_databases)
scape_test(NAME proto_test LABEL unit SRCS proto/model_io_test.cc LINK scape_proto scape_databases)

scape_script_test(NAME layering LABEL unit
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/layering/check_layering.sh ${PROJECT_SOURCE_DIR}
          ${PROJECT_BINARY_DIR}/link_graph.txt)
scape_script_test(NAME scape_cli LABEL integration
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/tools/scape_cli_test.sh $<TARGET_FILE:scape>)
scape_script_test(NAME synth_cli LABEL integration
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/tools/synth_cli_test.sh $<TARGET_FILE:scape>)
scape_script_test(NAME analyze_cli LABEL integration
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/tools/analyze_cli_test.sh $<TARGET_FILE:scape>)
scape_script_test(NAME register_cli LABEL integration
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/tools/register_cli_test.sh $<TARGET_FILE:scape>)
scape_script_test(NAME bench_register_cli LABEL data
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/tools/bench_register_cli_test.sh $<TARGET_FILE:scape>
          ${PROJECT_SOURCE_DIR}/../shared)
set_tests_properties(bench_register_cli PROPERTIES SKIP_RETURN_CODE 77)
scape_script_test(NAME progress_cli LABEL integration
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/tools/progress_cli_test.sh $<TARGET_FILE:scape>)
scape_script_test(NAME gltf_validator LABEL integration
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/tools/gltf_validator_test.sh $<TARGET_FILE:scape>
          ${PROJECT_SOURCE_DIR})
set_tests_properties(gltf_validator PROPERTIES SKIP_RETURN_CODE 77)
scape_script_test(NAME fit_cli LABEL slow
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/tools/fit_cli_test.sh $<TARGET_FILE:scape>)
add_subdirectory(server)
add_subdirectory(docker)
add_subdirectory(fuzz)
