# pcl_fuser_core: no PCL, no Python (SE(3), metrics, file formats, the FUSER engine).
# pcl_fuser: the PCL adapter and the classical pipeline, on top of the core.
file(GLOB PCL_FUSER_CORE_SOURCES CONFIGURE_DEPENDS
  ${CMAKE_CURRENT_SOURCE_DIR}/src/core/*.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/engine/*.cpp)
file(GLOB PCL_FUSER_PCL_SOURCES CONFIGURE_DEPENDS
  ${CMAKE_CURRENT_SOURCE_DIR}/src/classical/*.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/pcl/*.cpp)

add_library(pcl_fuser_core STATIC ${PCL_FUSER_CORE_SOURCES})
add_library(pcl_fuser::pcl_fuser_core ALIAS pcl_fuser_core)
target_include_directories(pcl_fuser_core PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(pcl_fuser_core PUBLIC Eigen3::Eigen OpenMP::OpenMP_CXX nlohmann_json::nlohmann_json)
target_compile_options(pcl_fuser_core PRIVATE -Wall -Wextra)
target_compile_definitions(pcl_fuser_core PUBLIC EIGEN_MAX_ALIGN_BYTES=16)
# The FUSER engine is compute-bound: -O3 for its sources whatever the build type.
file(GLOB PCL_FUSER_ENGINE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/engine/*.cpp)
set_source_files_properties(${PCL_FUSER_ENGINE_SOURCES} PROPERTIES COMPILE_OPTIONS -O3)

add_library(pcl_fuser STATIC ${PCL_FUSER_PCL_SOURCES})
add_library(pcl_fuser::pcl_fuser ALIAS pcl_fuser)
target_include_directories(pcl_fuser PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
  ${PCL_INCLUDE_DIRS})
target_link_libraries(pcl_fuser PUBLIC pcl_fuser_core ${PCL_LIBRARIES} PRIVATE nlohmann_json::nlohmann_json)
target_compile_definitions(pcl_fuser PUBLIC ${PCL_DEFINITIONS})
target_compile_definitions(pcl_fuser PRIVATE
  PCL_FUSER_MODEL_DIR_INSTALL="${PCL_FUSER_MODEL_DIR_INSTALL}"
  PCL_FUSER_MODEL_DIR_SOURCE="${PROJECT_SOURCE_DIR}/models")
target_compile_options(pcl_fuser PRIVATE -Wall -Wextra)

# Command-line tools: one file each in tools/.
file(GLOB PCL_FUSER_TOOLS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/tools/*.cpp)
set(PCL_FUSER_TOOL_TARGETS)
foreach(src ${PCL_FUSER_TOOLS})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE pcl_fuser nlohmann_json::nlohmann_json)
  list(APPEND PCL_FUSER_TOOL_TARGETS ${name})
endforeach()

install(TARGETS pcl_fuser_core pcl_fuser ${PCL_FUSER_TOOL_TARGETS} EXPORT pcl_fuserTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
  RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
