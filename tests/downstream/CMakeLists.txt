# A consumer of the installed package: find_package + link, nothing from the source tree.
cmake_minimum_required(VERSION 3.16)
project(pcl_fuser_downstream LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(pcl_fuser REQUIRED)

add_executable(downstream_consumer main.cpp)
target_link_libraries(downstream_consumer PRIVATE pcl_fuser::pcl_fuser)
