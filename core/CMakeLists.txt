# core: geometry, body model, synthesis, learning, fitting. Eigen, OpenCV, spdlog and absl only: never gRPC,
# protobuf or GL (checked by tests/layering).
find_library(METIS_LIBRARY metis REQUIRED)

add_library(scape_core
  body/human_skeleton.cc
  body/rotation.cc
  body/scape_model.cc
  body/skeleton.cc
  body/synthesizer.cc
  databases/database.cc
  databases/makehuman.cc
  databases/procedural_body.cc
  databases/tube_model.cc
  fit/annealed_search.cc
  fit/body_fitter.cc
  fit/kinematic_jumps.cc
  fit/bvh.cc
  fit/camera.cc
  fit/camera_io.cc
  fit/capture.cc
  fit/cpu_rasterizer.cc
  fit/fit_accuracy.cc
  fit/hypothesis_evaluator.cc
  fit/measurements.cc
  fit/mesh_registration.cc
  fit/sequence_fitter.cc
  fit/silhouette.cc
  fit/silhouette_renderer.cc
  geometry/implicit_mesh.cc
  geometry/level_of_detail.cc
  geometry/mesh_io.cc
  geometry/mesh_ops.cc
  geometry/mesh_preview.cc
  geometry/primitives.cc
  geometry/remesh.cc
  learn/scape_learner.cc
  util/file_io.cc
  util/worker_pool.cc)
target_include_directories(scape_core PUBLIC ${PROJECT_SOURCE_DIR} ${OpenCV_INCLUDE_DIRS})
# `#pragma omp simd` lets reductions in the hot loops vectorize without -ffast-math (no OpenMP runtime).
# No errno from the math functions (nothing here reads it after them): std::lrint and std::sqrt then
# compile to single instructions instead of calls (the rasterizer snaps every vertex with lrint).
target_compile_options(scape_core PRIVATE -fopenmp-simd -fno-math-errno)
target_link_libraries(scape_core
  PUBLIC Eigen3::Eigen absl::status absl::statusor absl::strings absl::str_format spdlog::spdlog
         opencv_core opencv_imgproc opencv_imgcodecs opencv_calib3d
  PRIVATE ${METIS_LIBRARY} nlohmann_json::nlohmann_json)
