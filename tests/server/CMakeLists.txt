# Daemon and client integration tests, against real daemons on ephemeral loopback ports:
# in-process (server_test, bad_input_test) and the scaped binary as a subprocess (scaped_process,
# the scape_client_cli script).
scape_test(NAME server_test LABEL integration SRCS server_test.cc bad_input_test.cc
  LINK scape_server scape_capture scape_databases scape_learn PkgConfig::HTTPLIB)
scape_test(NAME scaped_process_test LABEL integration SRCS scaped_process_test.cc
  LINK scape_server scape_client scape_databases)
target_compile_definitions(scaped_process_test PRIVATE SCAPED_PATH="$<TARGET_FILE:scaped>")
add_dependencies(scaped_process_test scaped)
scape_script_test(NAME scape_client_cli LABEL integration
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/client_cli_test.sh $<TARGET_FILE:scape> $<TARGET_FILE:scaped>
          $<TARGET_FILE:scape-client>)
# The daemon's parts on their own, without gRPC calls: the strand executor, fit admission, the
# stream's flow and the job manager (real jobs on a tube model).
scape_test(NAME server_unit_test LABEL unit
  SRCS strand_executor_test.cc fit_slots_test.cc stream_fit_flow_test.cc job_manager_test.cc
       log_format_test.cc
  LINK scape_server scape_databases)
# The client's stitching of a take from its chunks' results, without daemons.
scape_test(NAME client_unit_test LABEL unit SRCS stitch_take_test.cc LINK scape_client)
