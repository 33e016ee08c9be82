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
    WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
  set_tests_properties(pytest PROPERTIES TIMEOUT 1800
    ENVIRONMENT "PYTHONPATH=${PROJECT_SOURCE_DIR}/training:${CMAKE_BINARY_DIR}/python;PCL_FUSER_BIN_DIR=${CMAKE_RUNTIME_OUTPUT_DIRECTORY};PCL_FUSER_SHARED_DATA=${PCL_FUSER_SHARED_DATA}")
endif()

# Downstream project: install into a scratch prefix, then configure+build a consumer against it.
add_test(NAME downstream_find_package
  COMMAND ${CMAKE_COMMAND} -DBUILD_DIR=${CMAKE_BINARY_DIR} -DSOURCE_DIR=${CMAKE_CURRENT_SOURCE_DIR}/downstream
          -DWORK_DIR=${CMAKE_BINARY_DIR}/downstream_test -P ${CMAKE_CURRENT_SOURCE_DIR}/downstream/run_downstream.cmake)
set_tests_properties(downstream_find_package PROPERTIES TIMEOUT 900)
