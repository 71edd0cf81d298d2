# Daemon and client integration tests (issue 6), against real daemons on ephemeral loopback ports:
# in-process (server_test, bad_input_test) and the scaped binary as a subprocess (scaped_process,
# the scape_client_cli script).
scape_test(server_test server_test.cc bad_input_test.cc)
target_link_libraries(server_test PRIVATE scape_server)
scape_test(scaped_process_test scaped_process_test.cc)
target_link_libraries(scaped_process_test PRIVATE scape_server scape_client)
target_compile_definitions(scaped_process_test PRIVATE SCAPED_PATH="$<TARGET_FILE:scaped>")
add_dependencies(scaped_process_test scaped)
add_test(NAME scape_client_cli
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/client_cli_test.sh $<TARGET_FILE:scape> $<TARGET_FILE:scaped>
          $<TARGET_FILE:scape-client>)
