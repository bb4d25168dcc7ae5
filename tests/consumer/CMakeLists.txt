# A downstream project that finds an installed magcal with find_package (run by CTest:
# tests/consumer/run.sh installs the build tree into a temporary prefix first).
cmake_minimum_required(VERSION 3.20)
project(magcal_consumer LANGUAGES CXX)
find_package(magcal 0.1 REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE magcal::core magcal::io)
