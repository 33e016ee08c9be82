# ctest driver: install the build tree into a scratch prefix, then configure, build and run a
# consumer project against it. Usage:
#   cmake -DBUILD_DIR=<build> -DSOURCE_DIR=<tests/downstream> -DWORK_DIR=<scratch> -P run_downstream.cmake
foreach(v BUILD_DIR SOURCE_DIR WORK_DIR)
  if(NOT DEFINED ${v})
    message(FATAL_ERROR "run_downstream.cmake: -D${v}=... is required")
  endif()
endforeach()

file(REMOVE_RECURSE "${WORK_DIR}")
file(MAKE_DIRECTORY "${WORK_DIR}")
set(prefix "${WORK_DIR}/prefix")

function(step name)
  message(STATUS "downstream: ${name}: ${ARGN}")
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "downstream: step '${name}' failed (exit ${rc})\n--- stdout ---\n${out}\n--- stderr ---\n${err}")
  endif()
  set(step_output "${out}" PARENT_SCOPE)
endfunction()

step(install "${CMAKE_COMMAND}" --install "${BUILD_DIR}" --prefix "${prefix}")
if(NOT EXISTS "${prefix}/lib/cmake/pcl_fuser/pcl_fuserConfig.cmake" AND
   NOT EXISTS "${prefix}/lib64/cmake/pcl_fuser/pcl_fuserConfig.cmake")
  file(GLOB_RECURSE found "${prefix}/*pcl_fuserConfig.cmake")
  if(NOT found)
    message(FATAL_ERROR "downstream: the install has no pcl_fuserConfig.cmake under ${prefix}")
  endif()
endif()

step(configure "${CMAKE_COMMAND}" -S "${SOURCE_DIR}" -B "${WORK_DIR}/build"
     "-DCMAKE_PREFIX_PATH=${prefix}" -DCMAKE_BUILD_TYPE=Release)
step(build "${CMAKE_COMMAND}" --build "${WORK_DIR}/build" --parallel 2)

find_program(consumer downstream_consumer PATHS "${WORK_DIR}/build" NO_DEFAULT_PATH)
if(NOT consumer)
  message(FATAL_ERROR "downstream: the consumer binary was not built")
endif()
step(run "${consumer}" "${WORK_DIR}")
if(NOT step_output MATCHES "downstream ok")
  message(FATAL_ERROR "downstream: unexpected output: ${step_output}")
endif()
message(STATUS "downstream: ${step_output}")
