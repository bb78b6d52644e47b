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
# The Python package, where it was built: importable from the prefix alone.
file(GLOB site "${WORK}/prefix/lib/python3*/dist-packages")
if(site)
  execute_process(COMMAND "${CMAKE_COMMAND}" -E env "PYTHONPATH=${site}" PYTHONDONTWRITEBYTECODE=1
                          /usr/bin/python3 -c
                          "import stablerl; m = stablerl.make_model('two_queue'); print(stablerl.__version__, m)"
                  OUTPUT_VARIABLE py COMMAND_ERROR_IS_FATAL ANY)
  message(STATUS "installed Python package imports: ${py}")
endif()
file(REMOVE_RECURSE "${WORK}")
