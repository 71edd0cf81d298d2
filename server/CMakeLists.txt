# server: `scaped`, the fitting daemon — the service, sessions, jobs, executors, metrics — as a
# library (scape_server, which tests start in-process) and a thin main. Depends on everything below.
add_library(scape_server
  call_admission.cc
  call_log.cc
  config.cc
  daemon.cc
  daemon_state.cc
  fit_reactor.cc
  fit_setup.cc
  fitting_service.cc
  info_handlers.cc
  job_handlers.cc
  job_manager.cc
  log_format.cc
  metrics.cc
  metrics_http.cc
  model_engine.cc
  request_validation.cc
  session.cc
  session_handlers.cc
  strand_executor.cc
  stream_fit_flow.cc
  stream_fit_reactor.cc
  watch_job_reactor.cc)
target_include_directories(scape_server PUBLIC ${PROJECT_SOURCE_DIR})
target_compile_definitions(scape_server PRIVATE SCAPE_VERSION="${PROJECT_VERSION}")
target_link_libraries(scape_server
  PUBLIC scape_fit scape_raster scape_render scape_proto scape_service_proto gRPC::grpc++ gRPC::grpc++_reflection
         spdlog::spdlog Threads::Threads
  PRIVATE PkgConfig::HTTPLIB)

set_property(GLOBAL APPEND PROPERTY SCAPE_LIBRARIES scape_server)

add_executable(scaped scaped_main.cc)
target_link_libraries(scaped PRIVATE scape_server CLI11::CLI11)
target_compile_definitions(scaped PRIVATE SCAPE_VERSION_STRING="${PROJECT_VERSION}")
