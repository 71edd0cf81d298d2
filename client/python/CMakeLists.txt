# client/python: scape_client, the Python client of scaped for scripts, on Debian's python3-grpcio,
# python3-protobuf, python3-numpy and python3-pil (PNGs; never pip). Its gRPC stubs are generated at
# build time into ${CMAKE_CURRENT_BINARY_DIR}/gen (scape/v1/fitting_service_pb2*.py; never
# committed), and the ctest `python_client` runs tests/python/test_client.py against real scaped
# processes. Without the interpreter, its packages or grpc_python_plugin, the target and the test
# are skipped with a STATUS message naming what is missing.

# Debian's interpreter, not a pyenv or virtualenv one on PATH that lacks grpc; override with
# -DSCAPE_PYTHON3=/path/to/python3.
find_program(SCAPE_PYTHON3 NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH
             DOC "Python 3 with grpc, google.protobuf, numpy and PIL (Debian's /usr/bin/python3)")
find_program(SCAPE_GRPC_PYTHON_PLUGIN grpc_python_plugin
             DOC "protoc plugin of the Python gRPC stubs (Debian's protobuf-compiler-grpc)")

set(scape_python_missing "")
if(NOT SCAPE_PYTHON3)
  set(scape_python_missing "/usr/bin/python3 (set SCAPE_PYTHON3)")
else()
  foreach(module_package grpc:python3-grpcio google.protobuf:python3-protobuf numpy:python3-numpy
                         PIL:python3-pil)
    string(REPLACE ":" ";" pair ${module_package})
    list(GET pair 0 module)
    list(GET pair 1 package)
    execute_process(COMMAND ${SCAPE_PYTHON3} -c "import ${module}"
                    RESULT_VARIABLE import_result OUTPUT_QUIET ERROR_QUIET)
    if(NOT import_result EQUAL 0)
      list(APPEND scape_python_missing "${package} (${SCAPE_PYTHON3} cannot import ${module})")
    endif()
  endforeach()
endif()
if(NOT SCAPE_GRPC_PYTHON_PLUGIN)
  list(APPEND scape_python_missing "grpc_python_plugin (Debian's protobuf-compiler-grpc)")
endif()
if(scape_python_missing)
  list(JOIN scape_python_missing ", " missing_text)
  message(STATUS "client/python: no Python client stubs and no python_client test: missing "
                 "${missing_text}")
  return()
endif()
message(STATUS "client/python: Python client with ${SCAPE_PYTHON3}")

set(SCAPE_PYTHON_STUBS_DIR ${CMAKE_CURRENT_BINARY_DIR}/gen)
set(scape_python_proto ${PROJECT_SOURCE_DIR}/proto/scape/v1/fitting_service.proto)
set(scape_python_stubs
  ${SCAPE_PYTHON_STUBS_DIR}/scape/v1/fitting_service_pb2.py
  ${SCAPE_PYTHON_STUBS_DIR}/scape/v1/fitting_service_pb2_grpc.py)
# -I proto keeps the proto's path: fitting_service_pb2_grpc.py imports `scape.v1.fitting_service_pb2`,
# found with gen/ on sys.path (scape_client/_stubs.py).
add_custom_command(
  OUTPUT ${scape_python_stubs}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${SCAPE_PYTHON_STUBS_DIR}
  COMMAND protobuf::protoc --python_out=${SCAPE_PYTHON_STUBS_DIR}
          --grpc_python_out=${SCAPE_PYTHON_STUBS_DIR}
          --plugin=protoc-gen-grpc_python=${SCAPE_GRPC_PYTHON_PLUGIN}
          -I ${PROJECT_SOURCE_DIR}/proto ${scape_python_proto}
  DEPENDS ${scape_python_proto}
  COMMENT "protoc + grpc_python_plugin scape/v1/fitting_service.proto (Python stubs)")
add_custom_target(scape_python_stubs ALL DEPENDS ${scape_python_stubs})

# The client against real daemons: model info, Fit, StreamFit (numpy and PNG frames), jobs, tokens,
# TLS and the errors of bad input. Tens of seconds on 2 cores.
add_test(NAME python_client
  COMMAND ${SCAPE_PYTHON3} ${PROJECT_SOURCE_DIR}/tests/python/test_client.py
          --scape $<TARGET_FILE:scape> --scaped $<TARGET_FILE:scaped>
          --scape-client $<TARGET_FILE:scape-client>)
set_tests_properties(python_client PROPERTIES
  LABELS integration
  TIMEOUT 300
  ENVIRONMENT "PYTHONPATH=${CMAKE_CURRENT_SOURCE_DIR}:${SCAPE_PYTHON_STUBS_DIR};PYTHONDONTWRITEBYTECODE=1")
