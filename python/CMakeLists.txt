# The Python package `stablerl`: the compiled core stablerl._core (pybind11) and the pure-Python
# files beside it, assembled in build/python/stablerl so that PYTHONPATH=build/python imports
# it straight from the build tree; `cmake --install` puts it into the prefix's dist-packages.
pybind11_add_module(stablerl_python MODULE src/module.cpp src/errors.cpp src/models.cpp
  src/policies.cpp src/envs.cpp src/runs.cpp)
target_link_libraries(stablerl_python PRIVATE stablerl_eval fmt::fmt)
target_include_directories(stablerl_python PRIVATE src)
target_compile_options(stablerl_python PRIVATE -Wall -Wextra -Werror)
set(STABLERL_PYTHON_DIR ${PROJECT_BINARY_DIR}/python/stablerl)
set_target_properties(stablerl_python PROPERTIES OUTPUT_NAME _core
                      LIBRARY_OUTPUT_DIRECTORY ${STABLERL_PYTHON_DIR})
set(STABLERL_PYTHON_FILES stablerl/__init__.py stablerl/_env.py stablerl/_spaces.py
    stablerl/__init__.pyi stablerl/py.typed)
foreach(file ${STABLERL_PYTHON_FILES})
  configure_file(${file} ${PROJECT_BINARY_DIR}/python/${file} COPYONLY)
endforeach()

# Debian's python3 looks in <prefix>/lib/python3.X/dist-packages (/usr/local by default).
set(STABLERL_PYTHON_INSTALL_DIR
    "lib/python${Python3_VERSION_MAJOR}.${Python3_VERSION_MINOR}/dist-packages"
    CACHE STRING "where cmake --install puts the Python package, relative to the prefix")
if(STABLERL_INSTALL)
  install(TARGETS stablerl_python LIBRARY DESTINATION ${STABLERL_PYTHON_INSTALL_DIR}/stablerl)
  foreach(file ${STABLERL_PYTHON_FILES})
    install(FILES ${file} DESTINATION ${STABLERL_PYTHON_INSTALL_DIR}/stablerl)
  endforeach()
endif()

if(STABLERL_BUILD_TESTS)
  add_test(NAME python.pytest
           COMMAND ${Python3_EXECUTABLE} -m pytest -q -p no:cacheprovider
                   ${CMAKE_CURRENT_SOURCE_DIR}/tests)
  foreach(example compare_policies q_learning)
    add_test(NAME python.example.${example}
             COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/examples/python/${example}.py 2000)
    set_tests_properties(python.example.${example} PROPERTIES
      ENVIRONMENT "PYTHONPATH=${PROJECT_BINARY_DIR}/python;PYTHONDONTWRITEBYTECODE=1")
  endforeach()
  set_tests_properties(python.pytest PROPERTIES
    ENVIRONMENT "PYTHONPATH=${PROJECT_BINARY_DIR}/python;STABLERL_BIN=$<TARGET_FILE:stablerl>;PYTHONDONTWRITEBYTECODE=1"
    TIMEOUT 600)
endif()
