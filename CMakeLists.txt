cmake_minimum_required(VERSION 3.20)
project(magcal VERSION 0.1.0 DESCRIPTION "Magnetometer calibration: hard and soft iron, heading"
        LANGUAGES CXX)

if(CMAKE_CURRENT_SOURCE_DIR STREQUAL CMAKE_SOURCE_DIR)
  set(MAGCAL_MASTER_PROJECT ON)
else()
  set(MAGCAL_MASTER_PROJECT OFF)
endif()

option(MAGCAL_BUILD_DESKTOP "Build magcal::io and the magcal command-line tool" ON)
option(MAGCAL_BUILD_TESTS "Build the tests" ${MAGCAL_MASTER_PROJECT})
option(MAGCAL_BUILD_BENCH "Build the benchmarks" ${MAGCAL_MASTER_PROJECT})
option(MAGCAL_INSTALL "Generate the install target" ${MAGCAL_MASTER_PROJECT})

if(MAGCAL_MASTER_PROJECT AND NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

find_package(Eigen3 3.3 REQUIRED NO_MODULE)

# ---------------------------------------------------------------------------------------------
# Firmware tier: magcal::core. Fixed-size Eigen, no heap in streaming paths, no exceptions, no I/O.
set(MAGCAL_CORE_SOURCES
    src/core/minmax.cpp
    src/core/sphere_fit.cpp
    src/core/circle_fit.cpp
    src/core/ellipsoid_rls.cpp
    src/core/ellipsoid_fit.cpp
    src/core/ml_fit.cpp
    src/core/crb.cpp
    src/core/model_selection.cpp
    src/core/geomag.cpp
    src/core/alignment.cpp)

list(TRANSFORM MAGCAL_CORE_SOURCES PREPEND ${CMAKE_CURRENT_SOURCE_DIR}/
     OUTPUT_VARIABLE MAGCAL_CORE_SOURCES_ABS)

# The WMM / IGRF coefficients as constexpr tables, generated (and checked) at configure time from
# data/geomag/; the core parses no text at run time.
include(cmake/embed_geomag.cmake)
set(MAGCAL_GEOMAG_COEFFICIENTS ${CMAKE_CURRENT_BINARY_DIR}/generated/geomag_coefficients.cpp)
magcal_embed_geomag(OUTPUT ${MAGCAL_GEOMAG_COEFFICIENTS}
                    HEADER ${CMAKE_CURRENT_SOURCE_DIR}/src/core/geomag_coefficients.hpp
                    WMM2025 ${CMAKE_CURRENT_SOURCE_DIR}/data/geomag/WMM2025.COF
                    WMM2020 ${CMAKE_CURRENT_SOURCE_DIR}/data/geomag/WMM2020.COF
                    IGRF14 ${CMAKE_CURRENT_SOURCE_DIR}/data/geomag/IGRF14.shc)
list(APPEND MAGCAL_CORE_SOURCES ${MAGCAL_GEOMAG_COEFFICIENTS})
list(APPEND MAGCAL_CORE_SOURCES_ABS ${MAGCAL_GEOMAG_COEFFICIENTS})
add_library(magcal_core ${MAGCAL_CORE_SOURCES})
add_library(magcal::core ALIAS magcal_core)
set_target_properties(magcal_core PROPERTIES EXPORT_NAME core OUTPUT_NAME magcal_core)
target_compile_features(magcal_core PUBLIC cxx_std_20)
target_include_directories(magcal_core PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
                                              $<INSTALL_INTERFACE:include>)
target_link_libraries(magcal_core PUBLIC Eigen3::Eigen)
target_compile_options(magcal_core PRIVATE $<$<CXX_COMPILER_ID:GNU,Clang>:-Wall -Wextra -Wpedantic>
                                           # GCC 12 false positive inside Eigen 3.4 LDLT
                                           $<$<CXX_COMPILER_ID:GNU>:-Wno-maybe-uninitialized>)

# ---------------------------------------------------------------------------------------------
# Desktop tier: magcal::io and the CLI.
if(MAGCAL_BUILD_DESKTOP)
  find_package(fmt REQUIRED)
  find_package(nlohmann_json 3 REQUIRED)
  find_package(CLI11 REQUIRED)
  find_package(Threads REQUIRED)

  add_library(magcal_io
              src/io/sample_reader.cpp
              src/io/text_fields.cpp
              src/io/header_columns.cpp
              src/io/axis_remap.cpp
              src/io/bulk_reader_posix.cpp
              src/io/calibration_json.cpp
              src/io/atomic_file.cpp
              src/io/simulate.cpp
              src/io/bounded_samples.cpp
              src/io/svg_plot.cpp
              src/io/html_report.cpp
              src/io/html_report_sections.cpp)
  add_library(magcal::io ALIAS magcal_io)
  set_target_properties(magcal_io PROPERTIES EXPORT_NAME io OUTPUT_NAME magcal_io)
  target_include_directories(magcal_io PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
                                              $<INSTALL_INTERFACE:include>)
  target_link_libraries(magcal_io PUBLIC magcal::core nlohmann_json::nlohmann_json Threads::Threads
                                PRIVATE fmt::fmt)
  target_compile_options(magcal_io PRIVATE $<$<CXX_COMPILER_ID:GNU,Clang>:-Wall -Wextra>)

  # The calibration pipeline (fit, gate, quality, verdict) with typed options: every front end
  # calls it (include/magcal/pipeline/calibrate.hpp, docs/architecture.md).
  add_library(magcal_pipeline
              src/pipeline/options.cpp
              src/pipeline/methods.cpp
              src/pipeline/quality.cpp
              src/pipeline/calibrate.cpp
              src/pipeline/record.cpp)
  add_library(magcal::pipeline ALIAS magcal_pipeline)
  set_target_properties(magcal_pipeline PROPERTIES EXPORT_NAME pipeline
                                                   OUTPUT_NAME magcal_pipeline)
  target_include_directories(magcal_pipeline
                             PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
                                    $<INSTALL_INTERFACE:include>)
  target_link_libraries(magcal_pipeline PUBLIC magcal::io magcal::core nlohmann_json::nlohmann_json
                                        PRIVATE fmt::fmt)
  target_compile_options(magcal_pipeline PRIVATE $<$<CXX_COMPILER_ID:GNU,Clang>:-Wall -Wextra>)

  add_executable(magcal
                 src/cli/main.cpp
                 src/cli/fit_command.cpp
                 src/cli/apply_command.cpp
                 src/cli/field_command.cpp
                 src/cli/heading_command.cpp
                 src/cli/simulate_command.cpp
                 src/cli/report_command.cpp
                 src/cli/load_samples.cpp
                 src/cli/fit_flags.cpp
                 src/cli/input_hints.cpp
                 src/cli/geomag_options.cpp
                 src/cli/coverage_report.cpp)
  target_link_libraries(magcal PRIVATE magcal::pipeline magcal::io magcal::core fmt::fmt
                                       nlohmann_json::nlohmann_json CLI11::CLI11)
  target_compile_options(magcal PRIVATE $<$<CXX_COMPILER_ID:GNU,Clang>:-Wall -Wextra>)
endif()

if(MAGCAL_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

option(MAGCAL_BUILD_EXAMPLES "Build the examples" ${MAGCAL_MASTER_PROJECT})
if(MAGCAL_BUILD_EXAMPLES)
  add_subdirectory(examples)
endif()

# libFuzzer targets for the readers (clang only; scripts/fuzz.sh), see docs/reliability.md.
option(MAGCAL_BUILD_FUZZERS "Build the libFuzzer targets (needs clang)" OFF)
if(MAGCAL_BUILD_FUZZERS)
  add_subdirectory(fuzz)
endif()

if(MAGCAL_BUILD_BENCH AND MAGCAL_BUILD_DESKTOP)
  add_subdirectory(bench)
endif()

if(MAGCAL_INSTALL)
  include(GNUInstallDirs)
  include(CMakePackageConfigHelpers)
  set(_targets magcal_core)
  if(MAGCAL_BUILD_DESKTOP)
    list(APPEND _targets magcal_io magcal_pipeline magcal)
  endif()
  install(TARGETS ${_targets} EXPORT magcalTargets
          RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR}
          LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
          ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
  install(DIRECTORY include/magcal DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
  install(EXPORT magcalTargets NAMESPACE magcal:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/magcal)
  configure_package_config_file(cmake/magcalConfig.cmake.in
                                ${CMAKE_CURRENT_BINARY_DIR}/magcalConfig.cmake
                                INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/magcal)
  write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/magcalConfigVersion.cmake
                                   COMPATIBILITY SameMajorVersion)
  install(FILES ${CMAKE_CURRENT_BINARY_DIR}/magcalConfig.cmake
                ${CMAKE_CURRENT_BINARY_DIR}/magcalConfigVersion.cmake
          DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/magcal)
endif()
