cmake_minimum_required(VERSION 3.16)
# C is enabled only because Debian's VTK 9.1 (pulled in by PCL) needs MPI::MPI_C, which FindMPI
# creates only when the C language is on; without it the generate step fails.
project(pcl_fuser VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(PCL_FUSER_BUILD_TESTS "Build the GoogleTest suite" ON)
option(PCL_FUSER_BUILD_PYTHON "Build the pybind11 module" ON)
option(PCL_FUSER_BUILD_EXAMPLES "Build the examples" ON)
option(PCL_FUSER_BUILD_BENCH "Build the benchmark binaries" ON)
option(PCL_FUSER_SANITIZE "Build with AddressSanitizer + UndefinedBehaviorSanitizer" OFF)
option(PCL_FUSER_BUILD_FUZZ "Build the libFuzzer harnesses in tests/fuzz (needs clang)" OFF)

set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
set(CMAKE_ARCHIVE_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)

if(PCL_FUSER_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
  # Eigen switches to its own aligned malloc (offset header) under ASan, while Debian's PCL
  # libraries free Eigen storage with plain free(): every Eigen buffer crossing into PCL is a
  # "bad-free". glibc and ASan malloc are 16-byte aligned, which is all SSE2 Eigen needs.
  add_compile_definitions(EIGEN_MALLOC_ALREADY_ALIGNED=1)
endif()

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(OpenMP REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(PCL 1.10 REQUIRED COMPONENTS common search kdtree filters features registration io)

include(GNUInstallDirs)
set(PCL_FUSER_MODEL_DIR_INSTALL ${CMAKE_INSTALL_FULL_DATADIR}/pcl_fuser/models)

add_subdirectory(pcl_fuser)

if(PCL_FUSER_BUILD_PYTHON)
  add_subdirectory(python_bindings)
endif()
if(PCL_FUSER_BUILD_EXAMPLES)
  add_subdirectory(examples)
endif()
if(PCL_FUSER_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(PCL_FUSER_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

# Package config so downstream projects can find_package(pcl_fuser) and link pcl_fuser::pcl_fuser.
include(CMakePackageConfigHelpers)
configure_package_config_file(cmake/pcl_fuserConfig.cmake.in
  ${CMAKE_BINARY_DIR}/pcl_fuserConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/pcl_fuser)
write_basic_package_version_file(${CMAKE_BINARY_DIR}/pcl_fuserConfigVersion.cmake
  COMPATIBILITY SameMajorVersion)
install(FILES ${CMAKE_BINARY_DIR}/pcl_fuserConfig.cmake ${CMAKE_BINARY_DIR}/pcl_fuserConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/pcl_fuser)
install(EXPORT pcl_fuserTargets NAMESPACE pcl_fuser::
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/pcl_fuser)
install(DIRECTORY models/ DESTINATION ${CMAKE_INSTALL_DATADIR}/pcl_fuser/models
  FILES_MATCHING PATTERN "*.safetensors" PATTERN "*.md")
