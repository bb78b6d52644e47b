cmake_minimum_required(VERSION 3.25)
project(stablerl VERSION 0.2.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(PROJECT_IS_TOP_LEVEL AND NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

# Tests, benchmarks and examples are for people working on stablerl itself: off by default when
# another project pulls it in with add_subdirectory or FetchContent.
option(STABLERL_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(STABLERL_TSAN "Build the libraries and the parallel tests only, with ThreadSanitizer" OFF)
option(STABLERL_BUILD_TESTS "Build the GoogleTest suite" ${PROJECT_IS_TOP_LEVEL})
option(STABLERL_BUILD_BENCH "Build the Google Benchmark programs in bench/" ${PROJECT_IS_TOP_LEVEL})
option(STABLERL_BUILD_EXAMPLES "Build the programs in examples/" ${PROJECT_IS_TOP_LEVEL})
option(STABLERL_INSTALL "Generate the install rules and the CMake package" ${PROJECT_IS_TOP_LEVEL})
option(STABLERL_FUZZ "Build only the libFuzzer targets in fuzz/ (needs clang)" OFF)

# The Python module builds wherever its Debian packages are (pybind11-dev, python3-dev,
# python3-numpy, python3-pytest; scripts/install-deps.sh installs them), always against
# /usr/bin/python3, whose numpy and pytest those are.
if(NOT DEFINED Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python3_EXECUTABLE /usr/bin/python3)
endif()
set(PYBIND11_FINDPYTHON ON)
find_package(Python3 COMPONENTS Interpreter Development.Module QUIET)
find_package(pybind11 CONFIG QUIET)
set(STABLERL_PYTHON_DEFAULT OFF)
if(Python3_FOUND AND pybind11_FOUND AND NOT STABLERL_FUZZ)
  set(STABLERL_PYTHON_DEFAULT ${PROJECT_IS_TOP_LEVEL})
endif()
option(STABLERL_PYTHON "Build the Python module stablerl" ${STABLERL_PYTHON_DEFAULT})
if(STABLERL_PYTHON)
  # The static libraries end up inside a shared module.
  set(CMAKE_POSITION_INDEPENDENT_CODE ON)
endif()

find_package(CLI11 CONFIG REQUIRED)
find_package(nlohmann_json CONFIG REQUIRED)
find_package(fmt CONFIG REQUIRED)
find_package(TBB CONFIG REQUIRED)
find_package(absl CONFIG REQUIRED)
find_package(tomlplusplus CONFIG REQUIRED)
# pcg-cpp: the reference that stablerl's own PCG64 is tested against (tests only).
find_path(PCG_INCLUDE_DIR pcg_random.hpp REQUIRED)
find_path(BOOST_MATH_INCLUDE_DIR boost/math/distributions/students_t.hpp REQUIRED)

if(STABLERL_FUZZ)
  add_subdirectory(fuzz)
  return()
endif()

include(GNUInstallDirs)

# Warnings are errors for stablerl's own targets only; nothing of this reaches a consumer.
function(stablerl_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Werror)
endfunction()
if(STABLERL_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()
if(STABLERL_TSAN)
  add_compile_options(-fsanitize=thread -fno-omit-frame-pointer)
  add_link_options(-fsanitize=thread)
endif()

# One library per layer, so that the link graph enforces DESIGN.md's "arrows point down".
# Each is exported as stablerl::<layer>; stablerl::stablerl is all of them.
function(stablerl_library target export_name)
  add_library(${target} STATIC ${ARGN})
  add_library(stablerl::${export_name} ALIAS ${target})
  set_target_properties(${target} PROPERTIES EXPORT_NAME ${export_name})
  stablerl_warnings(${target})
endfunction()

configure_file(cmake/version.cpp.in ${PROJECT_BINARY_DIR}/generated/version.cpp @ONLY)
stablerl_library(stablerl_core core
  src/core/error.cpp src/core/params.cpp src/core/param_spec.cpp src/core/rng.cpp
  src/core/model.cpp src/core/theory.cpp src/core/atomic_file.cpp src/core/memory.cpp src/core/cholesky.cpp
  src/core/shadow_average.cpp
  ${PROJECT_BINARY_DIR}/generated/version.cpp)
target_include_directories(stablerl_core PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(stablerl_core PRIVATE fmt::fmt)

file(GLOB STABLERL_NETWORK_FILES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/networks/*.toml)
set(STABLERL_NETWORKS_CPP ${PROJECT_BINARY_DIR}/generated/builtin_networks.cpp)
add_custom_command(
  OUTPUT ${STABLERL_NETWORKS_CPP}
  COMMAND ${CMAKE_COMMAND} -DDIR=${PROJECT_SOURCE_DIR}/networks -DOUT=${STABLERL_NETWORKS_CPP}
          -P ${PROJECT_SOURCE_DIR}/cmake/embed_networks.cmake
  DEPENDS ${STABLERL_NETWORK_FILES} ${PROJECT_SOURCE_DIR}/cmake/embed_networks.cmake
  COMMENT "Embedding networks/*.toml")

stablerl_library(stablerl_models models
  src/models/queue_params.cpp src/models/queueing.cpp src/models/single_server.cpp
  src/models/registry.cpp src/models/random_walk.cpp src/models/workload.cpp
  src/models/network_spec.cpp src/models/network.cpp ${STABLERL_NETWORKS_CPP})
target_link_libraries(stablerl_models PUBLIC stablerl_core PRIVATE fmt::fmt
                      tomlplusplus::tomlplusplus)

stablerl_library(stablerl_planning planning
  src/planning/boltzmann.cpp src/planning/oracle.cpp src/planning/sparse_sampling.cpp
  src/planning/planner_policy.cpp src/planning/rules.cpp src/planning/value_iteration.cpp
  src/planning/grid_oracle.cpp src/planning/grid_split_level.cpp src/planning/grid_sampler.cpp src/planning/multinomial.cpp src/planning/outcome_counts.cpp src/planning/adaptive_policy.cpp src/planning/average_cost.cpp
  src/planning/oracle_registry.cpp src/planning/policy_registry.cpp src/planning/box_mdp.cpp
  src/planning/box_sweep.cpp src/planning/anderson.cpp src/planning/q_learning.cpp
  src/planning/tabular_registry.cpp src/planning/work_conserving.cpp src/planning/leaf_value.cpp
  src/planning/rollout_policy.cpp src/planning/rollout_registry.cpp
  src/planning/quadratic_policy.cpp src/planning/server_greedy.cpp src/planning/policy_search.cpp
  src/planning/quadratic_registry.cpp src/planning/quadratic_file.cpp)
target_link_libraries(stablerl_planning PUBLIC stablerl_models PRIVATE fmt::fmt
                      absl::flat_hash_set TBB::tbb tomlplusplus::tomlplusplus)

stablerl_library(stablerl_eval eval
  src/eval/simulate.cpp src/eval/aggregate.cpp src/eval/report.cpp src/eval/stability.cpp
  src/eval/plot.cpp src/eval/gnuplot_script.cpp src/eval/chart_scripts.cpp src/eval/run.cpp
  src/eval/run_folder.cpp src/eval/experiment.cpp src/eval/run_files.cpp src/eval/env.cpp src/eval/settings.cpp src/eval/sweep.cpp
  src/eval/sweep_merge.cpp)
target_link_libraries(stablerl_eval PUBLIC stablerl_planning nlohmann_json::nlohmann_json
                      PRIVATE fmt::fmt TBB::tbb tomlplusplus::tomlplusplus)
target_include_directories(stablerl_eval SYSTEM PRIVATE ${BOOST_MATH_INCLUDE_DIR})

add_library(stablerl_all INTERFACE)
add_library(stablerl::stablerl ALIAS stablerl_all)
set_target_properties(stablerl_all PROPERTIES EXPORT_NAME stablerl)
target_link_libraries(stablerl_all INTERFACE stablerl_eval)

# Timing kernels shared by `stablerl bench` and bench/ (not part of the installed library).
add_library(stablerl_bench_kernels STATIC bench/bench_kernels.cpp bench/careful_kernel.cpp)
stablerl_warnings(stablerl_bench_kernels)
target_include_directories(stablerl_bench_kernels PUBLIC ${PROJECT_SOURCE_DIR}/bench)
target_link_libraries(stablerl_bench_kernels PUBLIC stablerl_eval PRIVATE fmt::fmt TBB::tbb)

add_executable(stablerl apps/cli/main.cpp apps/cli/cli_common.cpp apps/cli/cmd_run.cpp
  apps/cli/cmd_theory.cpp apps/cli/cmd_bench.cpp apps/cli/cmd_plot.cpp
  apps/cli/cmd_experiment.cpp apps/cli/cmd_network.cpp apps/cli/cmd_list.cpp
  apps/cli/cmd_sweep.cpp)
# Sweeps across MPI ranks where OpenMPI is installed (libopenmpi-dev); without it sweeps run in
# one process and `mpirun stablerl sweep` is refused.
find_package(MPI COMPONENTS CXX QUIET)
option(STABLERL_MPI "Distribute sweeps over MPI ranks" ${MPI_CXX_FOUND})
if(STABLERL_MPI)
  target_sources(stablerl PRIVATE apps/cli/cell_source_mpi.cpp)
  target_link_libraries(stablerl PRIVATE MPI::MPI_CXX)
else()
  target_sources(stablerl PRIVATE apps/cli/cell_source_local.cpp)
endif()
stablerl_warnings(stablerl)
target_link_libraries(stablerl PRIVATE stablerl_eval stablerl_bench_kernels CLI11::CLI11 fmt::fmt
                      tomlplusplus::tomlplusplus TBB::tbb)
# The README and every script call build/stablerl, whatever the generator's layout.
set_target_properties(stablerl PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})

if(STABLERL_INSTALL)
  include(CMakePackageConfigHelpers)
  install(TARGETS stablerl_core stablerl_models stablerl_planning stablerl_eval stablerl_all
          EXPORT stablerlTargets
          ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
          INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
  install(TARGETS stablerl RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
  install(DIRECTORY include/stablerl DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
  set(STABLERL_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/stablerl)
  install(EXPORT stablerlTargets NAMESPACE stablerl:: DESTINATION ${STABLERL_CMAKE_DIR})
  configure_package_config_file(cmake/stablerlConfig.cmake.in
    ${PROJECT_BINARY_DIR}/stablerlConfig.cmake INSTALL_DESTINATION ${STABLERL_CMAKE_DIR})
  write_basic_package_version_file(${PROJECT_BINARY_DIR}/stablerlConfigVersion.cmake
    COMPATIBILITY SameMinorVersion)
  install(FILES ${PROJECT_BINARY_DIR}/stablerlConfig.cmake
          ${PROJECT_BINARY_DIR}/stablerlConfigVersion.cmake DESTINATION ${STABLERL_CMAKE_DIR})
endif()

if(STABLERL_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(STABLERL_BUILD_EXAMPLES)
  add_subdirectory(examples)
endif()
if(STABLERL_PYTHON)
  add_subdirectory(python)
endif()
if(STABLERL_BUILD_BENCH AND NOT STABLERL_SANITIZE)
  find_package(benchmark CONFIG REQUIRED)
  add_subdirectory(bench)
endif()
