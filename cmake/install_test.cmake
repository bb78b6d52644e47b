# CTest's install test, as fmt's find-package test does: install the build into a fresh prefix,
# build examples/ against it with find_package(stablerl) as an outside project would, run one.
#   cmake -DBUILD=<build dir> -DSOURCE=<source dir> -DWORK=<scratch dir> -P install_test.cmake
file(REMOVE_RECURSE "${WORK}")
execute_process(COMMAND "${CMAKE_COMMAND}" --install "${BUILD}" --prefix "${WORK}/prefix"
                COMMAND_ERROR_IS_FATAL ANY OUTPUT_QUIET)
execute_process(COMMAND "${CMAKE_COMMAND}" -S "${SOURCE}/examples" -B "${WORK}/build" -G Ninja
                        -DCMAKE_BUILD_TYPE=Release "-DCMAKE_PREFIX_PATH=${WORK}/prefix"
                COMMAND_ERROR_IS_FATAL ANY)
execute_process(COMMAND "${CMAKE_COMMAND}" --build "${WORK}/build" -j 2
                COMMAND_ERROR_IS_FATAL ANY)
execute_process(COMMAND "${WORK}/build/two_queue_grid" 300 OUTPUT_VARIABLE out
                COMMAND_ERROR_IS_FATAL ANY)
if(NOT out MATCHES "verdict")
  message(FATAL_ERROR "the installed example printed no verdict:\n${out}")
endif()
message(STATUS "installed package builds and runs:\n${out}")
file(REMOVE_RECURSE "${WORK}")
