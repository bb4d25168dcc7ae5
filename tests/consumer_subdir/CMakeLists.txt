# A project that embeds magcal's source with add_subdirectory, firmware style: the core only. Run by
# CTest through run.sh, which configures it with find_package of fmt, nlohmann_json, CLI11, GTest
# and benchmark disabled, so that magcal asking for any of them fails the configure.
cmake_minimum_required(VERSION 3.20)
project(magcal_subdir_consumer LANGUAGES CXX)

set(MAGCAL_SOURCE_DIR "" CACHE PATH "The magcal source tree")
if(NOT EXISTS "${MAGCAL_SOURCE_DIR}/CMakeLists.txt")
  message(FATAL_ERROR "MAGCAL_SOURCE_DIR='${MAGCAL_SOURCE_DIR}' is not the magcal source tree")
endif()

# How a parent project picks magcal's parts: normal variables before add_subdirectory.
set(MAGCAL_BUILD_IO OFF)
set(MAGCAL_BUILD_CLI OFF)
set(MAGCAL_BUILD_TESTS OFF)
set(MAGCAL_BUILD_BENCH OFF)
set(MAGCAL_BUILD_EXAMPLES OFF)
set(MAGCAL_INSTALL OFF)
add_subdirectory(${MAGCAL_SOURCE_DIR} magcal)

# Nothing of the desktop tier was defined, and the core links Eigen and nothing else.
foreach(target magcal_io magcal)
  if(TARGET ${target})
    message(FATAL_ERROR "consumer_subdir: magcal defined '${target}' with MAGCAL_BUILD_IO=OFF, "
                        "MAGCAL_BUILD_CLI=OFF")
  endif()
endforeach()
get_target_property(core_links magcal_core LINK_LIBRARIES)
if(NOT core_links STREQUAL "Eigen3::Eigen")
  message(FATAL_ERROR "consumer_subdir: magcal::core links '${core_links}', expected Eigen3::Eigen only")
endif()

add_executable(consumer_core main.cpp)
target_link_libraries(consumer_core PRIVATE magcal::core)

# For run.sh's build without CMake: where Eigen's headers are (magcal's Eigen3::Eigen is local to
# its directory).
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
file(GENERATE OUTPUT ${CMAKE_BINARY_DIR}/eigen_include_dirs.txt
     CONTENT "$<JOIN:$<TARGET_PROPERTY:Eigen3::Eigen,INTERFACE_INCLUDE_DIRECTORIES>,\n>\n")
