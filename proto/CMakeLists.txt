# proto: the wire and file formats and their conversion to core types. Depends on core (body for the
# model file; fit and camera for the service) and protobuf.
set(SCAPE_PROTO_FILES ${CMAKE_CURRENT_SOURCE_DIR}/scape/v1/model.proto)
set(SCAPE_PROTO_OUT ${CMAKE_CURRENT_BINARY_DIR}/gen)
file(MAKE_DIRECTORY ${SCAPE_PROTO_OUT})
set(SCAPE_PROTO_SRCS)
set(SCAPE_PROTO_HDRS)
foreach(proto ${SCAPE_PROTO_FILES})
  file(RELATIVE_PATH rel ${CMAKE_CURRENT_SOURCE_DIR} ${proto})
  string(REGEX REPLACE "\\.proto$" "" stem ${rel})
  list(APPEND SCAPE_PROTO_SRCS ${SCAPE_PROTO_OUT}/${stem}.pb.cc)
  list(APPEND SCAPE_PROTO_HDRS ${SCAPE_PROTO_OUT}/${stem}.pb.h)
  add_custom_command(
    OUTPUT ${SCAPE_PROTO_OUT}/${stem}.pb.cc ${SCAPE_PROTO_OUT}/${stem}.pb.h
    COMMAND protobuf::protoc --cpp_out=${SCAPE_PROTO_OUT} -I ${CMAKE_CURRENT_SOURCE_DIR} ${proto}
    DEPENDS ${proto}
    COMMENT "protoc ${rel}")
endforeach()

add_library(scape_proto
  ${SCAPE_PROTO_SRCS}
  model_io.cc)
target_include_directories(scape_proto PUBLIC ${SCAPE_PROTO_OUT} ${PROJECT_SOURCE_DIR})
target_link_libraries(scape_proto PUBLIC scape_body protobuf::libprotobuf)
set_property(GLOBAL APPEND PROPERTY SCAPE_LIBRARIES scape_proto)
# Generated code is not ours to warn about.
set_source_files_properties(${SCAPE_PROTO_SRCS} PROPERTIES COMPILE_OPTIONS "-w")

# The fitting service: messages, gRPC stubs and the proto <-> core conversions the daemon
# and the client share. Depends on core/fit, core/camera, protobuf and gRPC (never included by core or render).
set(SCAPE_SERVICE_PROTO ${CMAKE_CURRENT_SOURCE_DIR}/scape/v1/fitting_service.proto)
set(SCAPE_SERVICE_GEN
  ${SCAPE_PROTO_OUT}/scape/v1/fitting_service.pb.cc ${SCAPE_PROTO_OUT}/scape/v1/fitting_service.pb.h
  ${SCAPE_PROTO_OUT}/scape/v1/fitting_service.grpc.pb.cc
  ${SCAPE_PROTO_OUT}/scape/v1/fitting_service.grpc.pb.h)
add_custom_command(
  OUTPUT ${SCAPE_SERVICE_GEN}
  COMMAND protobuf::protoc --cpp_out=${SCAPE_PROTO_OUT} --grpc_out=${SCAPE_PROTO_OUT}
          --plugin=protoc-gen-grpc=${SCAPE_GRPC_CPP_PLUGIN}
          -I ${CMAKE_CURRENT_SOURCE_DIR} ${SCAPE_SERVICE_PROTO}
  DEPENDS ${SCAPE_SERVICE_PROTO}
  COMMENT "protoc + grpc_cpp_plugin scape/v1/fitting_service.proto")
add_library(scape_service_proto
  ${SCAPE_PROTO_OUT}/scape/v1/fitting_service.pb.cc
  ${SCAPE_PROTO_OUT}/scape/v1/fitting_service.grpc.pb.cc
  service_convert.cc)
target_include_directories(scape_service_proto PUBLIC ${SCAPE_PROTO_OUT} ${PROJECT_SOURCE_DIR})
target_link_libraries(scape_service_proto PUBLIC scape_fit scape_camera protobuf::libprotobuf gRPC::grpc++)
set_property(GLOBAL APPEND PROPERTY SCAPE_LIBRARIES scape_service_proto)
set_source_files_properties(
  ${SCAPE_PROTO_OUT}/scape/v1/fitting_service.pb.cc
  ${SCAPE_PROTO_OUT}/scape/v1/fitting_service.grpc.pb.cc PROPERTIES COMPILE_OPTIONS "-w")
