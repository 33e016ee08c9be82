# Fuzz harnesses (tests/fuzz/fuzz_<harness>.cpp) for the file readers.
#
# Always (with the tests): fuzz_replay_<harness> = harness + replay_main.cpp, built with the
# normal compiler against pcl_fuser_core, and a ctest fuzz_corpus_<harness> that feeds every
# file of corpus/<harness>/ and crashes/<harness>/ (fixed reproducers) through the harness.
#
# With -DPCL_FUSER_BUILD_FUZZ=ON and clang (-DCMAKE_CXX_COMPILER=clang++-14): libFuzzer binaries
# fuzz_<harness> (-fsanitize=fuzzer,address,undefined) built from only the core sources they
# need. Run, e.g.:  build-fuzz/bin/fuzz_ply -max_total_time=600 tests/fuzz/corpus/fuzz_ply
set(PCL_FUSER_FUZZ_HARNESSES fuzz_safetensors fuzz_ply fuzz_pose_io)
set(_src ${PROJECT_SOURCE_DIR}/pcl_fuser/src)
set(fuzz_safetensors_SOURCES ${_src}/engine/safetensors.cpp ${_src}/engine/model_config.cpp)
set(fuzz_ply_SOURCES ${_src}/core/ply_io.cpp ${_src}/core/io_util.cpp)
set(fuzz_pose_io_SOURCES ${_src}/core/pose_io.cpp ${_src}/core/io_util.cpp ${_src}/core/se3.cpp)

foreach(h ${PCL_FUSER_FUZZ_HARNESSES})
  add_executable(fuzz_replay_${h} ${CMAKE_CURRENT_SOURCE_DIR}/${h}.cpp ${CMAKE_CURRENT_SOURCE_DIR}/replay_main.cpp)
  target_link_libraries(fuzz_replay_${h} PRIVATE pcl_fuser_core)
  set(_inputs ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${h})
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/crashes/${h})
    list(APPEND _inputs ${CMAKE_CURRENT_SOURCE_DIR}/crashes/${h})
  endif()
  add_test(NAME fuzz_corpus_${h} COMMAND fuzz_replay_${h} ${_inputs})
  set_tests_properties(fuzz_corpus_${h} PROPERTIES TIMEOUT 120)
endforeach()

if(PCL_FUSER_BUILD_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "PCL_FUSER_BUILD_FUZZ needs clang (libFuzzer): -DCMAKE_CXX_COMPILER=clang++-14")
  endif()
  foreach(h ${PCL_FUSER_FUZZ_HARNESSES})
    add_executable(${h} ${CMAKE_CURRENT_SOURCE_DIR}/${h}.cpp ${${h}_SOURCES})
    target_include_directories(${h} PRIVATE ${PROJECT_SOURCE_DIR}/pcl_fuser/include)
    target_link_libraries(${h} PRIVATE Eigen3::Eigen nlohmann_json::nlohmann_json)
    target_compile_definitions(${h} PRIVATE EIGEN_MAX_ALIGN_BYTES=16)
    target_compile_options(${h} PRIVATE -g -O1 -fno-omit-frame-pointer
      -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined)
    target_link_options(${h} PRIVATE -fsanitize=fuzzer,address,undefined)
  endforeach()
endif()
