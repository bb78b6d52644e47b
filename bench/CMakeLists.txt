add_executable(stablerl_bench bench_oracle.cpp)
stablerl_warnings(stablerl_bench)
target_link_libraries(stablerl_bench PRIVATE stablerl_bench_kernels benchmark::benchmark TBB::tbb)
