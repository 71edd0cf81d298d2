cmake_minimum_required(VERSION 3.20)
project(scape VERSION 0.1.0 LANGUAGES C CXX)

# C++20, Release by default, warnings on. Every module is one library whose link list shows the layer
# it sits on (DESIGN.md, "Modules"; README's layout table): core/* <- render, proto <- server, client,
# tools. tests/layering checks the link graph written below against tests/layering/layers.txt.
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_FLAGS_RELEASE "-O3 -DNDEBUG")

option(SCAPE_NATIVE "Tune the code for the building CPU (-march=native); off for portable images" ON)
if(SCAPE_NATIVE)
  add_compile_options(-march=native)
endif()
add_compile_options(-Wall -Wextra -Wno-unused-parameter)
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  # GCC 12 reports false maybe-uninitialized and array-bounds warnings inside its AVX-512
  # intrinsics when inlining Eigen 3.4 fixed-size code.
  add_compile_options(-Wno-maybe-uninitialized -Wno-array-bounds)
endif()
# Sanitizer builds (scripts/sanitize.sh): SCAPE_SANITIZE is -fsanitize's list, e.g.
# "address,undefined" or "thread"; every error stops the program. SCAPE_FUZZ (clang only) builds
# the libFuzzer targets of tests/fuzz (with SCAPE_SANITIZE=address,undefined: scripts/fuzz.sh).
set(SCAPE_SANITIZE "" CACHE STRING "sanitizers to build with (-fsanitize=...), empty for none")
option(SCAPE_FUZZ "Build the libFuzzer targets of tests/fuzz (clang)" OFF)
if(SCAPE_SANITIZE)
  add_compile_options(-fsanitize=${SCAPE_SANITIZE} -fno-sanitize-recover=all
                      -fno-omit-frame-pointer -g1)
  add_link_options(-fsanitize=${SCAPE_SANITIZE})
  set(CMAKE_CXX_FLAGS_RELEASE "-O1 -DNDEBUG")
endif()
if(SCAPE_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "SCAPE_FUZZ needs clang (libFuzzer): -DCMAKE_CXX_COMPILER=clang++")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(absl REQUIRED)
find_package(spdlog REQUIRED)
find_package(Protobuf REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(GTest REQUIRED)
find_package(benchmark REQUIRED)
find_package(Threads REQUIRED)
# Ceres (core/analysis only: the L-BFGS gradient solver and jets).
find_package(Ceres REQUIRED)
# toml++ (Pose2Sim calibrations) and tinygltf (animated glTF results).
find_package(tomlplusplus 3 REQUIRED)
find_package(TinyGLTF REQUIRED)
# gRPC (the daemon, the client and their stubs only; core and render never see it).
find_package(gRPC CONFIG REQUIRED)
find_program(SCAPE_GRPC_CPP_PLUGIN grpc_cpp_plugin REQUIRED)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs calib3d videoio)
# cpp-httplib: the daemon's Prometheus metrics endpoint (and the tests' HTTP client).
find_package(PkgConfig REQUIRED)
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)

enable_testing()
include(GoogleTest)

add_subdirectory(core)
add_subdirectory(render)
add_subdirectory(proto)
add_subdirectory(server)
add_subdirectory(client)
add_subdirectory(tools)
add_subdirectory(bench)
add_subdirectory(tests)

# The link graph of the project's targets, one line each: "target: the scape targets it links
# directly", for tests/layering.
get_property(scape_libraries GLOBAL PROPERTY SCAPE_LIBRARIES)
set(scape_link_graph "")
foreach(target ${scape_libraries} scape scaped scape-client)
  get_target_property(links ${target} LINK_LIBRARIES)
  set(deps "")
  foreach(link ${links})
    if(link MATCHES "^scape")
      string(APPEND deps " ${link}")
    endif()
  endforeach()
  string(APPEND scape_link_graph "${target}:${deps}\n")
endforeach()
file(WRITE ${PROJECT_BINARY_DIR}/link_graph.txt "${scape_link_graph}")
