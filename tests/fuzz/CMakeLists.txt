# Fuzz targets of every parser of outside data (one LLVMFuzzerTestOneInput per file, *_fuzz.cc).
# Every build replays each target's seed corpus (corpus/<target>) and the inputs of every crash
# the fuzzers found (regressions/<target>) through replay_main.cc: ctest fuzz_replay_<target>.
# With SCAPE_FUZZ (clang, scripts/fuzz.sh) each target is also a libFuzzer binary <target>_fuzz.
add_library(scape_fuzz_input STATIC fuzz_input.cc)
target_include_directories(scape_fuzz_input PUBLIC ${PROJECT_SOURCE_DIR})

# target:libraries (comma-separated)
set(scape_fuzz_targets
  rig_json:scape_camera
  rig_opencv:scape_camera
  rig_text:scape_camera
  model:scape_proto,scape_body
  mask:scape_silhouette
  request:scape_server,scape_databases
  capture:scape_capture
  bvh:scape_body
  mesh:scape_geometry
  fit_json:scape_capture)
foreach(entry ${scape_fuzz_targets})
  string(REPLACE ":" ";" pair ${entry})
  list(GET pair 0 name)
  list(GET pair 1 libs)
  string(REPLACE "," ";" libs ${libs})
  add_executable(${name}_fuzz_replay ${name}_fuzz.cc replay_main.cc)
  target_link_libraries(${name}_fuzz_replay PRIVATE scape_fuzz_input ${libs})
  set(inputs ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name})
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/regressions/${name})
    list(APPEND inputs ${CMAKE_CURRENT_SOURCE_DIR}/regressions/${name})
  endif()
  add_test(NAME fuzz_replay_${name} COMMAND ${name}_fuzz_replay ${inputs})
  set_tests_properties(fuzz_replay_${name} PROPERTIES LABELS unit)
  if(SCAPE_FUZZ)
    add_executable(${name}_fuzz ${name}_fuzz.cc)
    target_link_libraries(${name}_fuzz PRIVATE scape_fuzz_input ${libs})
    target_link_options(${name}_fuzz PRIVATE -fsanitize=fuzzer)
  endif()
endforeach()
