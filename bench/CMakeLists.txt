add_executable(stablerl_bench bench_oracle.cpp)
stablerl_warnings(stablerl_bench)
target_link_libraries(stablerl_bench PRIVATE stablerl_bench_kernels benchmark::benchmark TBB::tbb)

# The benchmarks are timed by hand, never in CI; this one runs there only to show that its two
# pinned threads end (and that it refuses a process kept off CPU 0 or 1).
if(STABLERL_BUILD_TESTS)
  add_test(NAME bench.line_between_cores
           COMMAND stablerl_bench --benchmark_filter=BM_LineBetweenCores --benchmark_min_time=0.01)
  set_tests_properties(bench.line_between_cores PROPERTIES TIMEOUT 60
                       PASS_REGULAR_EXPRESSION "BM_LineBetweenCores/real_time")
endif()
