# client: `scape-client`, the thin client of scaped: the client library (channels, round
# robin, credentials, retries, result files) and the CLI. Depends on proto and
# core/capture (capture folders, result files), never on the learner or the databases.
add_library(scape_client scape_client.cc client_io.cc)
target_include_directories(scape_client PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(scape_client
  PUBLIC scape_capture scape_service_proto gRPC::grpc++ nlohmann_json::nlohmann_json)

set_property(GLOBAL APPEND PROPERTY SCAPE_LIBRARIES scape_client)

# The fit flags `scape fit` and scape-client share (fit_flags.h): CLI11 on core/fit's options.
add_library(scape_fit_flags fit_flags.cc)
target_include_directories(scape_fit_flags PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(scape_fit_flags PUBLIC scape_fit CLI11::CLI11)
set_property(GLOBAL APPEND PROPERTY SCAPE_LIBRARIES scape_fit_flags)

add_executable(scape-client client_main.cc)
target_link_libraries(scape-client PRIVATE scape_client scape_fit_flags CLI11::CLI11)
add_subdirectory(python)
