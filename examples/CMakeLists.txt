# The example programs. Built in the stablerl tree (add_subdirectory) and, as a standalone
# project, against an installed stablerl: cmake -S examples -B B -DCMAKE_PREFIX_PATH=PREFIX.
cmake_minimum_required(VERSION 3.25)
project(stablerl_examples LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

if(PROJECT_IS_TOP_LEVEL)
  find_package(stablerl 0.2 CONFIG REQUIRED)
endif()

foreach(example two_queue_grid custom_model)
  add_executable(${example} ${example}.cpp)
  target_compile_options(${example} PRIVATE -Wall -Wextra -Wpedantic -Werror)
  target_link_libraries(${example} PRIVATE stablerl::stablerl)
endforeach()

if(NOT PROJECT_IS_TOP_LEVEL AND STABLERL_BUILD_TESTS)
  add_test(NAME example.two_queue_grid COMMAND two_queue_grid 600)
  add_test(NAME example.custom_model COMMAND custom_model 800)
endif()
