# core: one library per folder, each linking only the layers below it (DESIGN.md, "Modules"; the
# table in tests/layering/layers.txt is what tests/layering checks the link graph and the includes
# against). Eigen, OpenCV, spdlog, absl and nlohmann-json (and Ceres in analysis) only: never gRPC,
# protobuf or GL.
find_library(METIS_LIBRARY metis REQUIRED)

# scape_add_library(NAME <target> SRCS <files> [PUBLIC_LINK_LIBS <libs>] [PRIVATE_LINK_LIBS <libs>])
# A core module: includes rooted at the repository, the hot-loop flags, and its name recorded in the
# global property SCAPE_LIBRARIES for the link-graph check.
function(scape_add_library)
  cmake_parse_arguments(ARG "" "NAME" "SRCS;PUBLIC_LINK_LIBS;PRIVATE_LINK_LIBS" ${ARGN})
  add_library(${ARG_NAME} ${ARG_SRCS})
  target_include_directories(${ARG_NAME} PUBLIC ${PROJECT_SOURCE_DIR})
  # `#pragma omp simd` lets reductions in the hot loops vectorize without -ffast-math (no OpenMP
  # runtime). No errno from the math functions (nothing here reads it after them): std::lrint and
  # std::sqrt then compile to single instructions instead of calls.
  target_compile_options(${ARG_NAME} PRIVATE -fopenmp-simd -fno-math-errno)
  target_link_libraries(${ARG_NAME} PUBLIC ${ARG_PUBLIC_LINK_LIBS} PRIVATE ${ARG_PRIVATE_LINK_LIBS})
  set_property(GLOBAL APPEND PROPERTY SCAPE_LIBRARIES ${ARG_NAME})
endfunction()

add_subdirectory(util)
add_subdirectory(geometry)
add_subdirectory(camera)
add_subdirectory(raster)
add_subdirectory(silhouette)
add_subdirectory(body)
add_subdirectory(measure)
add_subdirectory(analysis)
add_subdirectory(databases)
add_subdirectory(learn)
add_subdirectory(fit)
add_subdirectory(synth)
add_subdirectory(capture)
add_subdirectory(register)
