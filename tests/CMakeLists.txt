find_package(GTest REQUIRED)
include(GoogleTest)

set(PCL_FUSER_SHARED_DATA "${PROJECT_SOURCE_DIR}/../shared/data" CACHE PATH "Folder with the real test sequences")

# One GoogleTest binary per tests/cpp/test_*.cpp file.
file(GLOB PCL_FUSER_CPP_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cpp/test_*.cpp)
foreach(src ${PCL_FUSER_CPP_TESTS})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE pcl_fuser GTest::gtest GTest::gtest_main nlohmann_json::nlohmann_json)
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/cpp)
  target_compile_definitions(${name} PRIVATE
    PCL_FUSER_SHARED_DATA="${PCL_FUSER_SHARED_DATA}"
    PCL_FUSER_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    PCL_FUSER_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
endforeach()

# Fuzz harnesses: corpus replay ctests fuzz_corpus_<harness>; libFuzzer binaries with PCL_FUSER_BUILD_FUZZ.
add_subdirectory(fuzz)

# Python tests (training package, bindings, CLI) through pytest with Debian's interpreter.
find_program(PCL_FUSER_SYSTEM_PYTHON NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(PCL_FUSER_SYSTEM_PYTHON)
  add_test(NAME pytest
    COMMAND ${PCL_FUSER_SYSTEM_PYTHON} -m pytest -q -x ${CMAKE_CURRENT_SOURCE_DIR}/python
            --ignore=${CMAKE_CURRENT_SOURCE_DIR}/python/test_readme_snippets.py
    WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
  # The README's snippets (see the end of this file), on their own so `ctest -R readme` runs them.
  add_test(NAME readme_snippets
    COMMAND ${PCL_FUSER_SYSTEM_PYTHON} -m pytest -q ${CMAKE_CURRENT_SOURCE_DIR}/python/test_readme_snippets.py
    WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
  set_tests_properties(pytest readme_snippets PROPERTIES TIMEOUT 1800
    ENVIRONMENT "PYTHONPATH=${PROJECT_SOURCE_DIR}/training:${CMAKE_BINARY_DIR}/python;PCL_FUSER_BIN_DIR=${CMAKE_RUNTIME_OUTPUT_DIRECTORY};PCL_FUSER_SHARED_DATA=${PCL_FUSER_SHARED_DATA}")
endif()

# Downstream project: install into a scratch prefix, then configure+build a consumer against it.
add_test(NAME downstream_find_package
  COMMAND ${CMAKE_COMMAND} -DBUILD_DIR=${CMAKE_BINARY_DIR} -DSOURCE_DIR=${CMAKE_CURRENT_SOURCE_DIR}/downstream
          -DWORK_DIR=${CMAKE_BINARY_DIR}/downstream_test -P ${CMAKE_CURRENT_SOURCE_DIR}/downstream/run_downstream.cmake)
set_tests_properties(downstream_find_package PROPERTIES TIMEOUT 900)

# README snippets. The ```cpp block of README.md becomes the body of a GoogleTest
# (tests/readme/test_readme_cpp.cpp.in), re-extracted whenever README.md changes; the other blocks
# are run by tests/python/test_readme_snippets.py (its own ctest entry, left out of `pytest`).
set(PCL_FUSER_README ${PROJECT_SOURCE_DIR}/README.md)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${PCL_FUSER_README})
file(READ ${PCL_FUSER_README} readme_text)
string(REGEX MATCHALL "```cpp\n" readme_cpp_fences "${readme_text}")
list(LENGTH readme_cpp_fences readme_cpp_count)
if(NOT readme_cpp_count EQUAL 1)
  message(FATAL_ERROR "README.md has ${readme_cpp_count} ```cpp blocks; tests/CMakeLists.txt compiles exactly one")
endif()
string(FIND "${readme_text}" "```cpp\n" readme_cpp_offset)
string(SUBSTRING "${readme_text}" 0 ${readme_cpp_offset} readme_before_cpp)
string(REGEX MATCHALL "\n" readme_newlines "${readme_before_cpp}")
list(LENGTH readme_newlines README_CPP_LINE)
math(EXPR README_CPP_LINE "${README_CPP_LINE} + 1")        # the opening fence
math(EXPR README_CPP_BODY_LINE "${README_CPP_LINE} + 1")   # the snippet's first line
string(REGEX MATCH "```cpp\n([^`]*)```" readme_cpp "${readme_text}")
set(readme_cpp "${CMAKE_MATCH_1}")
string(REGEX MATCHALL "#include[^\n]*" readme_cpp_includes "${readme_cpp}")
list(JOIN readme_cpp_includes "\n" README_CPP_INCLUDES)
string(REGEX REPLACE "#include[^\n]*" "" README_CPP_BODY "${readme_cpp}")  # keeps the line count
set(README_PATH ${PCL_FUSER_README})
configure_file(readme/test_readme_cpp.cpp.in ${CMAKE_CURRENT_BINARY_DIR}/readme/test_readme_cpp.cpp @ONLY)
add_executable(test_readme_cpp ${CMAKE_CURRENT_BINARY_DIR}/readme/test_readme_cpp.cpp)
target_link_libraries(test_readme_cpp PRIVATE pcl_fuser GTest::gtest GTest::gtest_main)
target_compile_definitions(test_readme_cpp PRIVATE PCL_FUSER_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
file(MAKE_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/readme_cpp)
add_test(NAME readme_cpp_snippet COMMAND test_readme_cpp
         WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/readme_cpp)
set_tests_properties(readme_cpp_snippet PROPERTIES TIMEOUT 600)
