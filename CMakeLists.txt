cmake_minimum_required(VERSION 3.20)
project(magcal VERSION 0.1.0 DESCRIPTION "Magnetometer calibration: hard and soft iron, heading"
        LANGUAGES CXX)

if(CMAKE_CURRENT_SOURCE_DIR STREQUAL CMAKE_SOURCE_DIR)
  set(MAGCAL_MASTER_PROJECT ON)
else()
  set(MAGCAL_MASTER_PROJECT OFF)
endif()

# ---------------------------------------------------------------------------------------------
# What gets built. magcal::core (the firmware tier) always; it needs only Eigen. The rest is
# opt-in or follows from whether magcal is the top-level project (docs/embedded.md):
#   MAGCAL_BUILD_IO   magcal::io, the desktop tier (fmt, nlohmann-json, Threads, OpenSSL)  default ON
#   MAGCAL_BUILD_CLI  the magcal executable; needs MAGCAL_BUILD_IO      default ON only top-level
#   MAGCAL_WERROR     -Werror on every magcal target                                  default OFF
include(CMakeDependentOption)

# MAGCAL_BUILD_DESKTOP, deprecated. When defined (-D, a cache entry left by an older magcal, or a
# parent project's variable) it sets MAGCAL_BUILD_IO and MAGCAL_BUILD_CLI to its value, with a
# deprecation warning, and its cache entry is removed: a -D applies once, to the configure it was
# given to, and later choices of MAGCAL_BUILD_IO / MAGCAL_BUILD_CLI are not overridden.
if(DEFINED MAGCAL_BUILD_DESKTOP)
  if(MAGCAL_BUILD_DESKTOP)
    set(_magcal_desktop ON)
  else()
    set(_magcal_desktop OFF)
  endif()
  message(DEPRECATION "MAGCAL_BUILD_DESKTOP is deprecated: use MAGCAL_BUILD_IO (magcal::io) and "
                      "MAGCAL_BUILD_CLI (the magcal executable). MAGCAL_BUILD_DESKTOP="
                      "${MAGCAL_BUILD_DESKTOP} sets both to ${_magcal_desktop}.")
  set(MAGCAL_BUILD_IO ${_magcal_desktop} CACHE BOOL "Build magcal::io (the desktop tier)" FORCE)
  set(MAGCAL_BUILD_CLI ${_magcal_desktop} CACHE BOOL "Build the magcal command-line tool" FORCE)
  # A parent project's normal variable of the same name would hide the cache entry.
  set(MAGCAL_BUILD_IO ${_magcal_desktop})
  set(MAGCAL_BUILD_CLI ${_magcal_desktop})
  unset(MAGCAL_BUILD_DESKTOP CACHE)
endif()

option(MAGCAL_BUILD_IO
       "Build magcal::io (the desktop tier: readers, JSON, reports; needs fmt, nlohmann-json)" ON)
# Off while MAGCAL_BUILD_IO is off (the CLI links magcal::io); the cached choice comes back with it.
cmake_dependent_option(MAGCAL_BUILD_CLI
                       "Build the magcal command-line tool (needs MAGCAL_BUILD_IO, and CLI11)"
                       ${MAGCAL_MASTER_PROJECT} "MAGCAL_BUILD_IO" OFF)
option(MAGCAL_BUILD_TESTS "Build the tests" ${MAGCAL_MASTER_PROJECT})
# The tests that compile magcal's sources again (label "slow": the strictly compiled core, the
# add_subdirectory and find_package consumers); ./scripts/test.sh turns them off, .ci/run on.
option(MAGCAL_BUILD_SLOW_TESTS "With MAGCAL_BUILD_TESTS, also the slow tests (label slow)" ON)
option(MAGCAL_BUILD_BENCH "Build the benchmarks (needs MAGCAL_BUILD_IO)" ${MAGCAL_MASTER_PROJECT})
option(MAGCAL_INSTALL "Generate the install target" ${MAGCAL_MASTER_PROJECT})
option(MAGCAL_WERROR "Treat compiler warnings as errors in every magcal target" OFF)

if(MAGCAL_MASTER_PROJECT AND NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

# Directory-scoped: every target defined from here on, in this directory and below (core, io, the
# CLI, tests, examples, bench, fuzzers), and none of a parent project's.
if(MAGCAL_WERROR)
  add_compile_options($<$<CXX_COMPILER_ID:GNU,Clang,AppleClang>:-Werror>
                      $<$<CXX_COMPILER_ID:MSVC>:/WX>)
endif()

# The warnings of magcal's own libraries and executables.
set(MAGCAL_WARNINGS $<$<CXX_COMPILER_ID:GNU,Clang,AppleClang>:-Wall -Wextra -Wpedantic>)

# magcal_add_library(<component> <source>...): the library magcal_<component>, alias and exported
# name magcal::<component>, public headers include/magcal/<component>/, C++20, magcal's warnings;
# installed with its headers and listed as a component of the installed package
# (find_package(magcal COMPONENTS <component>)).
function(magcal_add_library component)
  set(target magcal_${component})
  add_library(${target} ${ARGN})
  add_library(magcal::${component} ALIAS ${target})
  set_target_properties(${target} PROPERTIES EXPORT_NAME ${component} OUTPUT_NAME ${target})
  target_compile_features(${target} PUBLIC cxx_std_20)
  target_include_directories(${target} PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
                                              $<INSTALL_INTERFACE:include>)
  target_compile_options(${target} PRIVATE ${MAGCAL_WARNINGS})
  set_property(GLOBAL APPEND PROPERTY MAGCAL_LIBRARY_COMPONENTS ${component})
endfunction()

find_package(Eigen3 3.3 REQUIRED NO_MODULE)

# ---------------------------------------------------------------------------------------------
# Firmware tier: magcal::core. Fixed-size Eigen, no heap in streaming paths, no exceptions, no I/O.
# Needs Eigen only.
#
# A firmware build without CMake compiles exactly these files (every .cpp in src/core/) in C++20
# with include/ and Eigen 3.3+ on the include path (src/core/'s internal headers are found next to
# the sources); tests/consumer_subdir/run.sh does that with bare compiler calls (docs/embedded.md).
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
    # The WMM / IGRF coefficients as constexpr tables: generated by cmake/embed_geomag.cmake
    # from data/geomag/ and committed (the core parses no text at run time). The test
    # geomag_coefficients_up_to_date fails when it differs from what the data gives.
    src/core/geomag_coefficients.cpp
    src/core/alignment.cpp
    src/core/orientation_filter.cpp
    src/core/calibrator.cpp)

list(TRANSFORM MAGCAL_CORE_SOURCES PREPEND ${CMAKE_CURRENT_SOURCE_DIR}/
     OUTPUT_VARIABLE MAGCAL_CORE_SOURCES_ABS)

magcal_add_library(core ${MAGCAL_CORE_SOURCES})
target_link_libraries(magcal_core PUBLIC Eigen3::Eigen)
# GCC 12 false positive inside Eigen 3.4 LDLT
target_compile_options(magcal_core PRIVATE $<$<CXX_COMPILER_ID:GNU>:-Wno-maybe-uninitialized>)

# The C API (include/magcal/magcal.h, C99): magcal::capi, the core's calibrator, heading and
# geomagnetic model behind extern "C" calls on caller-provided storage. Firmware tier too: no heap,
# no exceptions (docs/embedded.md, "The C API").
magcal_add_library(capi src/capi/magcal_c.cpp)
target_link_libraries(magcal_capi PUBLIC magcal::core)

# ---------------------------------------------------------------------------------------------
# Desktop tier (MAGCAL_BUILD_IO): libraries on top of magcal::core that may allocate, throw, use
# threads and files. Each is a magcal_add_library() component in this block, after magcal_io which
# the others build on; their dependencies are found here (and in cmake/magcalConfig.cmake.in).
if(MAGCAL_BUILD_IO)
  find_package(fmt REQUIRED)
  find_package(nlohmann_json 3 REQUIRED)
  find_package(Threads REQUIRED)
  find_package(OpenSSL REQUIRED COMPONENTS Crypto)  # SHA-256 for the report's CSP script hash

  magcal_add_library(io
                     src/io/sample_reader.cpp
                     src/io/log_samples.cpp
                     src/io/ulog_reader.cpp
                     src/io/read_input.cpp
                     src/io/text_fields.cpp
                     src/io/header_columns.cpp
                     src/io/axis_remap.cpp
                     src/io/bulk_reader_posix.cpp
                     src/io/calibration_json.cpp
                     src/io/atomic_file.cpp
                     src/io/temporary_registry.cpp
                     src/io/simulate.cpp
                     src/io/bounded_samples.cpp
                     src/io/timed_series.cpp
                     src/io/stream_lines.cpp
                     src/io/serial_capture.cpp
                     src/io/dataflash_reader.cpp
                     src/io/svg_plot.cpp
                     src/io/sha256.cpp
                     src/io/html_report.cpp
                     src/io/html_report_sections.cpp
                     src/io/html_report_quality.cpp
                     src/io/html_report_view3d.cpp
                     src/io/motioncal_packet.cpp
                     src/io/frames.cpp
                     src/io/exports.cpp)
  target_link_libraries(magcal_io PUBLIC magcal::core nlohmann_json::nlohmann_json Threads::Threads
                                  PRIVATE fmt::fmt OpenSSL::Crypto)

  # The calibration pipeline (fit, gate, quality, verdict) with typed options: every front end
  # calls it (include/magcal/pipeline/calibrate.hpp, docs/architecture.md).
  magcal_add_library(pipeline
                     src/pipeline/options.cpp
                     src/pipeline/methods.cpp
                     src/pipeline/quality.cpp
                     src/pipeline/calibrate.cpp
                     src/pipeline/record.cpp)
  target_link_libraries(magcal_pipeline PUBLIC magcal::io magcal::core nlohmann_json::nlohmann_json
                                        PRIVATE fmt::fmt)

  # Further desktop libraries (magcal_add_library(<name> ...), linking magcal::io) go here.
endif()

# ---------------------------------------------------------------------------------------------
# The command-line tool (MAGCAL_BUILD_CLI, on top of the desktop tier).
if(MAGCAL_BUILD_CLI)
  find_package(CLI11 REQUIRED)
  add_executable(magcal
                 src/cli/main.cpp
                 src/cli/fit_command.cpp
                 src/cli/batch_command.cpp
                 src/cli/apply_command.cpp
                 src/cli/field_command.cpp
                 src/cli/heading_command.cpp
                 src/cli/heading_orientation.cpp
                 src/cli/simulate_command.cpp
                 src/cli/report_command.cpp
                 src/cli/export_command.cpp
                 src/cli/load_samples.cpp
                 src/cli/advice.cpp
                 src/cli/fit_flags.cpp
                 src/cli/input_hints.cpp
                 src/cli/geomag_options.cpp
                 src/cli/shared_options.cpp
                 src/cli/help_command.cpp
                 src/cli/coverage_report.cpp
                 src/cli/kept_columns.cpp
                 src/cli/accel_file.cpp
                 src/cli/output_paths.cpp
                 src/cli/std_streams.cpp
                 src/cli/live_command.cpp
                 src/cli/live_port.cpp
                 src/cli/live_session.cpp
                 src/cli/live_screen.cpp
                 src/cli/live_device.cpp)
  # magcal live: ncurses for the terminal interface, libserialport for --list (the port itself is
  # opened with POSIX termios: libserialport refuses a pseudo-terminal).
  set(CURSES_NEED_NCURSES TRUE)
  find_package(Curses REQUIRED)
  find_package(PkgConfig REQUIRED)
  pkg_check_modules(LIBSERIALPORT REQUIRED IMPORTED_TARGET libserialport)
  target_link_libraries(magcal PRIVATE magcal::pipeline magcal::io magcal::core fmt::fmt
                                       nlohmann_json::nlohmann_json CLI11::CLI11
                                       ${CURSES_LIBRARIES} PkgConfig::LIBSERIALPORT)
  target_include_directories(magcal PRIVATE ${CURSES_INCLUDE_DIRS})
  target_compile_options(magcal PRIVATE ${MAGCAL_WARNINGS})
  target_compile_definitions(magcal PRIVATE MAGCAL_VERSION="${PROJECT_VERSION}")
elseif(DEFINED CACHE{MAGCAL_BUILD_CLI} AND "$CACHE{MAGCAL_BUILD_CLI}" AND NOT MAGCAL_BUILD_IO)
  message(STATUS "magcal: not building the CLI: MAGCAL_BUILD_CLI needs MAGCAL_BUILD_IO")
endif()

# ---------------------------------------------------------------------------------------------
# The Python module `magcal` (python/, docs/python.md): pybind11 around magcal::pipeline. It
# targets one interpreter, Python3_EXECUTABLE (default /usr/bin/python3, Debian's, where
# python3-numpy, python3-dask and python3-pytest live; a PYTHON_EXECUTABLE given instead is
# taken; -DPython3_EXECUTABLE=... for another). Its pytest suite and `cmake --install` use the
# same interpreter. When that interpreter, its headers or pybind11 are missing the module is off,
# with a message; the configure goes on.
if(MAGCAL_BUILD_IO AND MAGCAL_MASTER_PROJECT)
  if(NOT DEFINED Python3_EXECUTABLE)
    if(DEFINED PYTHON_EXECUTABLE)
      set(Python3_EXECUTABLE "${PYTHON_EXECUTABLE}" CACHE FILEPATH "The Python of the module")
    else()
      set(Python3_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "The Python of the module")
    endif()
  endif()
  find_package(Python3 COMPONENTS Interpreter Development.Module QUIET)
  if(Python3_FOUND)
    find_package(pybind11 2.6 CONFIG QUIET)
  endif()
  if(Python3_FOUND AND pybind11_FOUND)
    set(_magcal_python_default ON)
  else()
    set(_magcal_python_default OFF)
    message(STATUS "magcal: the Python module is off: ${Python3_EXECUTABLE} with its headers "
                   "(python3-dev) and pybind11 (pybind11-dev) were not all found; give "
                   "-DPython3_EXECUTABLE=/path/to/python3 for another interpreter")
  endif()
  option(MAGCAL_BUILD_PYTHON "Build the Python module magcal (needs pybind11 and Python 3)"
         ${_magcal_python_default})
  if(MAGCAL_BUILD_PYTHON AND NOT _magcal_python_default)
    message(STATUS "magcal: MAGCAL_BUILD_PYTHON is ON but Python 3 or pybind11 is missing: off")
    set(MAGCAL_BUILD_PYTHON OFF)
  endif()
endif()
if(MAGCAL_BUILD_PYTHON)
  # The module links the static libraries, so they are built position-independent.
  set_target_properties(magcal_core magcal_io magcal_pipeline
                        PROPERTIES POSITION_INDEPENDENT_CODE ON)
  # One translation unit: pybind11 is heavy to compile.
  pybind11_add_module(magcal_python MODULE NO_EXTRAS python/magcal_module.cpp)
  target_link_libraries(magcal_python PRIVATE magcal::pipeline magcal::io magcal::core
                                              nlohmann_json::nlohmann_json)
  target_compile_options(magcal_python PRIVATE ${MAGCAL_WARNINGS})
  target_compile_definitions(magcal_python PRIVATE MAGCAL_VERSION="${PROJECT_VERSION}")
  # build/python/ holds the module and its stub: PYTHONPATH=build/python imports it.
  set(MAGCAL_PYTHON_DIR ${PROJECT_BINARY_DIR}/python)
  set_target_properties(magcal_python PROPERTIES OUTPUT_NAME magcal
                        LIBRARY_OUTPUT_DIRECTORY ${MAGCAL_PYTHON_DIR})
  configure_file(python/magcal.pyi ${MAGCAL_PYTHON_DIR}/magcal.pyi COPYONLY)
  # Installed under the prefix into the interpreter's site-packages path (sysconfig's platlib:
  # with the default prefix /usr/local, /usr/local/lib/python3.X/dist-packages on Debian).
  execute_process(COMMAND ${Python3_EXECUTABLE} -c
                          "import sysconfig; print(sysconfig.get_path('platlib'))"
                  OUTPUT_VARIABLE _magcal_platlib OUTPUT_STRIP_TRAILING_WHITESPACE)
  string(REGEX MATCH "lib/python3[.0-9]*/(dist|site)-packages$" _magcal_site "${_magcal_platlib}")
  if(NOT _magcal_site)
    set(_magcal_site lib/python${Python3_VERSION_MAJOR}.${Python3_VERSION_MINOR}/site-packages)
  endif()
  set(MAGCAL_PYTHON_INSTALL_DIR ${_magcal_site}
      CACHE STRING "Where cmake --install puts the Python module, relative to the prefix")
  if(MAGCAL_INSTALL)
    install(TARGETS magcal_python LIBRARY DESTINATION ${MAGCAL_PYTHON_INSTALL_DIR})
    install(FILES python/magcal.pyi DESTINATION ${MAGCAL_PYTHON_INSTALL_DIR})
  endif()
endif()

get_property(MAGCAL_LIBRARY_COMPONENTS GLOBAL PROPERTY MAGCAL_LIBRARY_COMPONENTS)
list(JOIN MAGCAL_LIBRARY_COMPONENTS ", " _magcal_libraries)
message(STATUS "magcal ${PROJECT_VERSION}: libraries ${_magcal_libraries}; CLI "
               "${MAGCAL_BUILD_CLI}; Python ${MAGCAL_BUILD_PYTHON}; tests ${MAGCAL_BUILD_TESTS}; "
               "-Werror ${MAGCAL_WERROR}")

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

if(MAGCAL_BUILD_BENCH)
  if(MAGCAL_BUILD_IO)
    add_subdirectory(bench)
  else()
    message(STATUS "magcal: not building the benchmarks: MAGCAL_BUILD_BENCH needs MAGCAL_BUILD_IO")
  endif()
endif()

if(MAGCAL_INSTALL)
  include(GNUInstallDirs)
  include(CMakePackageConfigHelpers)
  # The package's components: the libraries built (core, io, ...) and cli, the magcal executable
  # (magcal::magcal). cmake/magcalConfig.cmake.in declares them.
  set(MAGCAL_PACKAGE_COMPONENTS ${MAGCAL_LIBRARY_COMPONENTS})
  list(TRANSFORM MAGCAL_LIBRARY_COMPONENTS PREPEND magcal_ OUTPUT_VARIABLE _targets)
  if(MAGCAL_BUILD_CLI)
    list(APPEND _targets magcal)
    list(APPEND MAGCAL_PACKAGE_COMPONENTS cli)
  endif()
  install(TARGETS ${_targets} EXPORT magcalTargets
          RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR}
          LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
          ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
  # The public headers of the libraries built, and only those.
  foreach(_component IN LISTS MAGCAL_LIBRARY_COMPONENTS)
    if(IS_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/include/magcal/${_component})
      install(DIRECTORY include/magcal/${_component}
              DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/magcal)
    endif()
  endforeach()
  install(FILES include/magcal/magcal.h DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/magcal)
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
