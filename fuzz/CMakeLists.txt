# Built only by the `fuzz` preset (clang, libFuzzer): the network parser and the trajectory
# reader, each with what it needs.
file(GLOB STABLERL_NETWORK_FILES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/networks/*.toml)
set(STABLERL_NETWORKS_CPP ${CMAKE_CURRENT_BINARY_DIR}/builtin_networks.cpp)
add_custom_command(
  OUTPUT ${STABLERL_NETWORKS_CPP}
  COMMAND ${CMAKE_COMMAND} -DDIR=${PROJECT_SOURCE_DIR}/networks -DOUT=${STABLERL_NETWORKS_CPP}
          -P ${PROJECT_SOURCE_DIR}/cmake/embed_networks.cmake
  DEPENDS ${STABLERL_NETWORK_FILES} ${PROJECT_SOURCE_DIR}/cmake/embed_networks.cmake)
add_executable(network_spec_fuzz network_spec_fuzz.cpp
  ${PROJECT_SOURCE_DIR}/src/models/network_spec.cpp ${PROJECT_SOURCE_DIR}/src/models/queue_params.cpp
  ${PROJECT_SOURCE_DIR}/src/core/error.cpp ${PROJECT_SOURCE_DIR}/src/core/params.cpp
  ${PROJECT_SOURCE_DIR}/src/core/param_spec.cpp
  ${PROJECT_SOURCE_DIR}/src/core/model.cpp ${PROJECT_SOURCE_DIR}/src/core/rng.cpp
  ${STABLERL_NETWORKS_CPP})
target_include_directories(network_spec_fuzz PRIVATE ${PROJECT_SOURCE_DIR}/include)
target_include_directories(network_spec_fuzz SYSTEM PRIVATE ${PCG_INCLUDE_DIR})
target_compile_options(network_spec_fuzz PRIVATE -fsanitize=fuzzer,address,undefined -g -O1
                                                 -Wall -Wextra -Werror)
target_link_options(network_spec_fuzz PRIVATE -fsanitize=fuzzer,address,undefined)
target_link_libraries(network_spec_fuzz PRIVATE fmt::fmt tomlplusplus::tomlplusplus)

add_executable(trajectory_fuzz trajectory_fuzz.cpp ${PROJECT_SOURCE_DIR}/src/eval/run_files.cpp
  ${PROJECT_SOURCE_DIR}/src/core/error.cpp)
target_include_directories(trajectory_fuzz PRIVATE ${PROJECT_SOURCE_DIR}/include)
target_compile_options(trajectory_fuzz PRIVATE -fsanitize=fuzzer,address,undefined -g -O1
                                               -Wall -Wextra -Werror)
target_link_options(trajectory_fuzz PRIVATE -fsanitize=fuzzer,address,undefined)
target_link_libraries(trajectory_fuzz PRIVATE fmt::fmt nlohmann_json::nlohmann_json)

add_executable(chart_script_fuzz chart_script_fuzz.cpp
  ${PROJECT_SOURCE_DIR}/src/eval/chart_scripts.cpp ${PROJECT_SOURCE_DIR}/src/eval/gnuplot_script.cpp
  ${PROJECT_SOURCE_DIR}/src/core/atomic_file.cpp ${PROJECT_SOURCE_DIR}/src/core/error.cpp)
target_include_directories(chart_script_fuzz PRIVATE ${PROJECT_SOURCE_DIR}/include)
target_compile_options(chart_script_fuzz PRIVATE -fsanitize=fuzzer,address,undefined -g -O1
                                                 -Wall -Wextra -Werror)
target_link_options(chart_script_fuzz PRIVATE -fsanitize=fuzzer,address,undefined)
target_link_libraries(chart_script_fuzz PRIVATE fmt::fmt)
