# A project that uses an installed pcl_fuser:
#   cmake --install build --prefix /opt/pcl_fuser
#   cmake -S examples/downstream -B build-downstream -DCMAKE_PREFIX_PATH=/opt/pcl_fuser
#   cmake --build build-downstream && build-downstream/two_scans a.pcd b.pcd
cmake_minimum_required(VERSION 3.16)
project(pcl_fuser_downstream LANGUAGES C CXX)  # C: Debian's VTK (via PCL) needs MPI::MPI_C

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(pcl_fuser 0.1 REQUIRED)  # brings PCL, Eigen, OpenMP along

add_executable(two_scans main.cpp)
target_link_libraries(two_scans PRIVATE pcl_fuser::pcl_fuser)
