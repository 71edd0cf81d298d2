# The deployment files without a cluster or a container runtime: the Kubernetes manifests against
# the API's schema (Debian's python3-kubernetes) and each other, the Dockerfile and compose file,
# real daemons from the ConfigMap and the image's arguments; and the runtime image's file set run
# chrooted as its non-root user.
if(SCAPE_PYTHON3)
  scape_script_test(NAME docker_manifests LABEL integration
    COMMAND ${SCAPE_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/manifests_test.py ${PROJECT_SOURCE_DIR}
            $<TARGET_FILE:scaped> $<TARGET_FILE:scape> $<TARGET_FILE:scape-client>)
else()
  message(STATUS "tests/docker: no docker_manifests test: no /usr/bin/python3 (SCAPE_PYTHON3)")
endif()
scape_script_test(NAME docker_runtime_root LABEL integration
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/runtime_root_test.sh ${CMAKE_BINARY_DIR})
set_tests_properties(docker_runtime_root PROPERTIES SKIP_RETURN_CODE 77)
