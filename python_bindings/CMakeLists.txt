# Build for the interpreter the tests use (Debian's, with numpy), not whichever python3 comes first
# on PATH (pyenv shims); pass -DPython3_EXECUTABLE=... to choose another (setup.py does).
if(NOT Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python3_EXECUTABLE /usr/bin/python3)
endif()
find_package(Python3 REQUIRED COMPONENTS Interpreter Development)
find_package(pybind11 CONFIG REQUIRED)
file(GLOB PCL_FUSER_PY_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
if(PCL_FUSER_PY_SOURCES)
  pybind11_add_module(_pcl_fuser ${PCL_FUSER_PY_SOURCES})
  target_link_libraries(_pcl_fuser PRIVATE pcl_fuser nlohmann_json::nlohmann_json)
  target_compile_definitions(_pcl_fuser PRIVATE PCL_FUSER_VERSION="${PROJECT_VERSION}")
  set_target_properties(_pcl_fuser PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/python/pcl_fuser)
  # The pure-Python part of the package sits beside the extension in build/python/pcl_fuser.
  file(GLOB PCL_FUSER_PY_FILES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/pcl_fuser/*)
  foreach(f ${PCL_FUSER_PY_FILES})
    get_filename_component(fn ${f} NAME)
    configure_file(${f} ${CMAKE_BINARY_DIR}/python/pcl_fuser/${fn} COPYONLY)
  endforeach()
  # Relative to CMAKE_INSTALL_PREFIX. Debian's scheme (posix_local) reports
  # local/lib/python3.X/dist-packages, whose "local/" already stands for the /usr/local prefix:
  # drop it, so both --prefix /usr/local and /usr land on Debian's sys.path.
  execute_process(COMMAND ${Python3_EXECUTABLE} -c
    "import sysconfig; p = sysconfig.get_path('platlib', vars={'platbase': '', 'base': ''}).lstrip('/'); print(p[len('local/'):] if p.startswith('local/') else p)"
    OUTPUT_VARIABLE PCL_FUSER_PY_SITE_DEFAULT OUTPUT_STRIP_TRAILING_WHITESPACE)
  set(PCL_FUSER_PYTHON_INSTALL_DIR ${PCL_FUSER_PY_SITE_DEFAULT} CACHE STRING
    "Where 'make install' puts the pcl_fuser Python package (relative to the prefix)")
  set(PCL_FUSER_PY_SITE ${PCL_FUSER_PYTHON_INSTALL_DIR})
  install(TARGETS _pcl_fuser LIBRARY DESTINATION ${PCL_FUSER_PY_SITE}/pcl_fuser)
  install(FILES ${PCL_FUSER_PY_FILES} DESTINATION ${PCL_FUSER_PY_SITE}/pcl_fuser)
endif()
