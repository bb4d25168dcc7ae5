find_package(GTest REQUIRED)
include(GoogleTest)

# Every test executable: GoogleTest, registered with CTest one test case at a time.
function(magcal_add_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE GTest::gtest GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE
    MAGCAL_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data"
    MAGCAL_DATA_DIR="${PROJECT_SOURCE_DIR}/data")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60)
endfunction()

magcal_add_test(test_core
  core/test_minmax.cpp
  core/test_sphere_fit.cpp
  core/test_ellipsoid_rls.cpp
  core/test_ellipsoid_fit.cpp
  core/test_ml_fit.cpp
  core/test_model_selection.cpp
  core/test_seed_errata.cpp
  core/test_geomag.cpp
  core/test_heading.cpp
  core/test_alignment.cpp
  core/test_coverage.cpp)
target_link_libraries(test_core PRIVATE magcal::core)

# The firmware-tier contract, part 1: the core compiles with exceptions and RTTI off, warnings as
# errors, in double and in float; -Wdouble-promotion catches a float path silently computing in
# double (the core's double accumulators for float samples are explicit casts).
add_library(magcal_core_strict OBJECT ${MAGCAL_CORE_SOURCES_ABS} core/strict_instantiation.cpp)
target_include_directories(magcal_core_strict PRIVATE ${PROJECT_SOURCE_DIR}/include)
target_link_libraries(magcal_core_strict PRIVATE Eigen3::Eigen)
target_compile_features(magcal_core_strict PRIVATE cxx_std_20)
target_compile_options(magcal_core_strict PRIVATE
  -fno-exceptions -fno-rtti -Werror -Wall -Wextra -Wpedantic -Wdouble-promotion
  # GCC 12 false positive inside Eigen 3.4's LDLT (old_sign_vector), not in magcal code.
  $<$<CXX_COMPILER_ID:GNU>:-Wno-maybe-uninitialized>)

# Part 2: a streaming update and a batch fit run with Eigen's heap allocation trapped.
magcal_add_test(test_core_no_malloc core/test_no_malloc.cpp ${MAGCAL_CORE_SOURCES_ABS})
target_include_directories(test_core_no_malloc PRIVATE ${PROJECT_SOURCE_DIR}/include)
target_link_libraries(test_core_no_malloc PRIVATE Eigen3::Eigen)
target_compile_features(test_core_no_malloc PRIVATE cxx_std_20)
target_compile_definitions(test_core_no_malloc PRIVATE EIGEN_RUNTIME_NO_MALLOC)
target_compile_options(test_core_no_malloc PRIVATE -UNDEBUG)

if(MAGCAL_BUILD_DESKTOP)
  magcal_add_test(test_io
    io/test_sample_reader.cpp
    io/test_calibration_json.cpp
    io/test_atomic_file.cpp
    io/test_simulate.cpp)
  target_link_libraries(test_io PRIVATE magcal::io fmt::fmt)

  magcal_add_test(test_recordings core/test_recordings.cpp)
  target_link_libraries(test_recordings PRIVATE magcal::io magcal::core)

  magcal_add_test(test_cli cli/test_cli.cpp)
  target_compile_definitions(test_cli PRIVATE MAGCAL_EXE="$<TARGET_FILE:magcal>")
  add_dependencies(test_cli magcal)
endif()

# The build contract: an installed magcal is usable from another project through find_package.
if(MAGCAL_BUILD_DESKTOP AND MAGCAL_INSTALL)
  add_test(NAME find_package_consumer
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/consumer/run.sh ${PROJECT_BINARY_DIR})
endif()
