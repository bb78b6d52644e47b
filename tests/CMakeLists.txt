find_package(GTest CONFIG REQUIRED)
include(GoogleTest)

# ThreadSanitizer: the tests whose work runs on several threads (the parallel oracles and the
# split grid level, replications across threads, the search's candidates as parallel tasks),
# nothing else: the race detector slows code by 5 to 15 times.
if(STABLERL_TSAN)
  add_executable(stablerl_parallel_tests planning/test_parallel_oracle.cpp
                 planning/test_grid_oracle.cpp eval/test_simulate.cpp
                 planning/test_quadratic_policy.cpp)
  target_link_libraries(stablerl_parallel_tests PRIVATE stablerl_eval GTest::gtest
                        GTest::gtest_main TBB::tbb)
  target_include_directories(stablerl_parallel_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}
                             ${PROJECT_SOURCE_DIR}/src)
  target_include_directories(stablerl_parallel_tests SYSTEM PRIVATE ${PCG_INCLUDE_DIR})
  target_compile_definitions(stablerl_parallel_tests PRIVATE
                             STABLERL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  gtest_discover_tests(stablerl_parallel_tests DISCOVERY_TIMEOUT 120
                       TEST_FILTER "ParallelOracle.*:GridOracle.*Split*:Simulate.*Threads*:PolicySearch.IsTheSameOnAnyThreadCount"
                       PROPERTIES ENVIRONMENT "TSAN_OPTIONS=halt_on_error=1 second_deadlock_stack=1 suppressions=${PROJECT_SOURCE_DIR}/tests/tsan.supp")
  return()
endif()

add_executable(stablerl_tests
  core/test_params.cpp core/test_param_spec.cpp core/test_rng.cpp core/test_theory.cpp
  core/test_atomic_file.cpp core/test_cholesky.cpp
  models/test_single_server.cpp models/test_model_consistency.cpp models/test_network.cpp
  models/test_workload.cpp
  planning/test_boltzmann.cpp planning/test_sparse_sampling.cpp planning/test_oracle_vs_vi.cpp
  planning/test_baselines.cpp planning/test_value_iteration.cpp planning/test_grid_oracle.cpp planning/test_adaptive.cpp
  planning/test_policy_registry.cpp planning/test_box_solver.cpp
  planning/test_value_iteration_policy.cpp planning/test_q_learning.cpp
  planning/test_work_conserving.cpp planning/test_quadratic_policy.cpp planning/test_server_greedy.cpp planning/test_temperature.cpp planning/test_leaf_value.cpp
  planning/test_lookahead.cpp planning/test_parallel_oracle.cpp planning/test_multinomial.cpp planning/test_outcome_counts.cpp
  core/test_shadow_average.cpp core/test_inverse_cdf.cpp core/test_value_memo.cpp
  eval/test_simulate.cpp eval/test_report.cpp eval/test_stability.cpp eval/test_run.cpp)
target_link_libraries(stablerl_tests PRIVATE stablerl_eval GTest::gtest GTest::gtest_main TBB::tbb)
# src/ for the internal headers whose invariants the tests check (planning/box_mdp.hpp).
target_include_directories(stablerl_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/src)
target_include_directories(stablerl_tests SYSTEM PRIVATE ${PCG_INCLUDE_DIR})
target_compile_definitions(stablerl_tests PRIVATE STABLERL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
# Suites named *Slow (long simulations) carry the label `slow`: `ctest -LE slow` is the quick
# loop, `ctest` runs everything.
gtest_discover_tests(stablerl_tests DISCOVERY_TIMEOUT 60 TEST_FILTER "-*Slow.*")
gtest_discover_tests(stablerl_tests DISCOVERY_TIMEOUT 60 TEST_FILTER "*Slow.*"
                     PROPERTIES LABELS slow)

# The command itself: exit codes, error messages and files, by running build/stablerl.
add_executable(stablerl_cli_tests cli/test_cli.cpp cli/test_sweep.cpp)
target_link_libraries(stablerl_cli_tests PRIVATE stablerl_eval GTest::gtest GTest::gtest_main)
target_compile_definitions(stablerl_cli_tests PRIVATE STABLERL_BIN="$<TARGET_FILE:stablerl>"
                           STABLERL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
if(STABLERL_MPI AND MPIEXEC_EXECUTABLE)
  target_compile_definitions(stablerl_cli_tests PRIVATE STABLERL_MPIRUN="${MPIEXEC_EXECUTABLE}")
endif()
add_dependencies(stablerl_cli_tests stablerl)
gtest_discover_tests(stablerl_cli_tests DISCOVERY_TIMEOUT 60 TEST_FILTER "-*Slow.*")
gtest_discover_tests(stablerl_cli_tests DISCOVERY_TIMEOUT 60 TEST_FILTER "*Slow.*"
                     PROPERTIES LABELS slow)

# The installed package works from outside the tree: install, find_package, build, run.
if(STABLERL_INSTALL)
  add_test(NAME install.find_package
           COMMAND ${CMAKE_COMMAND} -DBUILD=${PROJECT_BINARY_DIR} -DSOURCE=${PROJECT_SOURCE_DIR}
                   -DWORK=${CMAKE_CURRENT_BINARY_DIR}/install-test
                   -P ${PROJECT_SOURCE_DIR}/cmake/install_test.cmake)
  set_tests_properties(install.find_package PROPERTIES LABELS "install;slow" TIMEOUT 900)
endif()

# docs/results.md's generator at its small caps, so that the page can always be regenerated.
if(Python3_Interpreter_FOUND AND Python3_VERSION VERSION_GREATER_EQUAL 3.11)
  add_test(NAME results.quick
           COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/scripts/results.py --quick
                   --skip-sweeps --bin $<TARGET_FILE:stablerl>
                   --page ${CMAKE_CURRENT_BINARY_DIR}/results-quick/results.md
                   --work ${CMAKE_CURRENT_BINARY_DIR}/results-quick/runs)
  set_tests_properties(results.quick PROPERTIES PASS_REGULAR_EXPRESSION "wrote .*results.md")
endif()

# bench/'s kernels, the peer-style reference and `stablerl bench --json` (tests/cli/test_bench.cpp).
add_executable(stablerl_bench_tests cli/test_bench.cpp)
stablerl_warnings(stablerl_bench_tests)
target_link_libraries(stablerl_bench_tests PRIVATE stablerl_bench_kernels GTest::gtest GTest::gtest_main)
target_compile_definitions(stablerl_bench_tests PRIVATE STABLERL_BIN="$<TARGET_FILE:stablerl>")
add_dependencies(stablerl_bench_tests stablerl)
gtest_discover_tests(stablerl_bench_tests DISCOVERY_TIMEOUT 60)
