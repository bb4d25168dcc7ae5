find_package(GTest REQUIRED)
include(GoogleTest)

# Every test executable: GoogleTest, registered with CTest one test case at a time.
#   magcal_add_test(<name> <source>... [LABELS <label>...])
# (No precompiled header: one of GoogleTest and Eigen saved a quarter of a test file's compile
# time, but g++ 12 then reported a false -Wstringop-overflow in test_sample_reader.cpp, an error
# under -Werror; docs/performance.md, "Build and test time".)
function(magcal_add_test name)
  cmake_parse_arguments(PARSE_ARGV 1 _test "" "" "LABELS")
  add_executable(${name} ${_test_UNPARSED_ARGUMENTS})
  target_link_libraries(${name} PRIVATE GTest::gtest GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE
    MAGCAL_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data"
    MAGCAL_DATA_DIR="${PROJECT_SOURCE_DIR}/data")
  if(_test_LABELS)
    gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS "${_test_LABELS}")
  else()
    gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60)
  endif()
endfunction()

magcal_add_test(test_core
  core/test_minmax.cpp
  core/test_sphere_fit.cpp
  core/test_ellipsoid_rls.cpp
  core/test_ellipsoid_fit.cpp
  core/test_ml_fit.cpp
  core/test_crb.cpp
  core/test_model_selection.cpp
  core/test_seed_errata.cpp
  core/test_geomag.cpp
  core/test_heading.cpp
  core/test_alignment.cpp
  core/test_stop_reason.cpp
  core/test_coverage.cpp
  core/test_numeric_scales.cpp
  core/test_orientation_filter.cpp)
target_link_libraries(test_core PRIVATE magcal::core)

# The C API from a C99 program, compiled as strictly as a firmware project would (the program
# checks a simulated calibration, heading, the geomagnetic model and the state blob; exit 0).
enable_language(C)
add_executable(test_capi_c capi/test_capi.c)
set_target_properties(test_capi_c PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON
                                             C_EXTENSIONS OFF LINKER_LANGUAGE CXX)
target_compile_options(test_capi_c PRIVATE -std=c99 -Wall -Wextra -Werror -pedantic)
target_link_libraries(test_capi_c PRIVATE magcal::capi m)
add_test(NAME capi_c99_program COMMAND test_capi_c)

# The slow tests (MAGCAL_BUILD_SLOW_TESTS, label "slow"): those that compile magcal's sources
# again -- the strictly compiled core below, the add_subdirectory and find_package consumers. A
# plain build has them; ./scripts/test.sh leaves them out and .ci/run runs them
# (scripts/test_slow.sh).
if(MAGCAL_BUILD_SLOW_TESTS)
  # The firmware-tier contract, part 1: the core compiles with exceptions and RTTI off, warnings
  # as errors, in double and in float; -Wdouble-promotion catches a float path silently computing
  # in double (the core's double accumulators for float samples are explicit casts). Compiled
  # with assertions on and EIGEN_RUNTIME_NO_MALLOC, so that part 2 links these same objects: the
  # core is compiled once more for both parts, not twice.
  add_library(magcal_core_strict OBJECT ${MAGCAL_CORE_SOURCES_ABS} core/strict_instantiation.cpp)
  target_include_directories(magcal_core_strict PRIVATE ${PROJECT_SOURCE_DIR}/include)
  target_link_libraries(magcal_core_strict PRIVATE Eigen3::Eigen)
  target_compile_features(magcal_core_strict PRIVATE cxx_std_20)
  target_compile_definitions(magcal_core_strict PRIVATE EIGEN_RUNTIME_NO_MALLOC)
  target_compile_options(magcal_core_strict PRIVATE
    -UNDEBUG -fno-exceptions -fno-rtti -Werror -Wall -Wextra -Wpedantic -Wdouble-promotion
    # GCC 12 false positive inside Eigen 3.4's LDLT (old_sign_vector), not in magcal code.
    $<$<CXX_COMPILER_ID:GNU>:-Wno-maybe-uninitialized>)

  # Part 2: a streaming update and a batch fit run with Eigen's heap allocation trapped (an
  # allocation fails an eigen_assert, hence -UNDEBUG).
  magcal_add_test(test_core_no_malloc core/test_no_malloc.cpp $<TARGET_OBJECTS:magcal_core_strict>
                  LABELS slow)
  target_include_directories(test_core_no_malloc PRIVATE ${PROJECT_SOURCE_DIR}/include)
  target_link_libraries(test_core_no_malloc PRIVATE Eigen3::Eigen)
  target_compile_features(test_core_no_malloc PRIVATE cxx_std_20)
  target_compile_definitions(test_core_no_malloc PRIVATE EIGEN_RUNTIME_NO_MALLOC)
  target_compile_options(test_core_no_malloc PRIVATE -UNDEBUG)
endif()

# The committed coefficient tables, src/core/geomag_coefficients.cpp, are byte for byte what
# cmake/embed_geomag.cmake generates from data/geomag/ (regenerated here into the build tree, with
# the generator's checks of every line of the three files); on a difference the test says how to
# regenerate. The other two show that the comparison and the checks can fail.
set(_embed_geomag ${PROJECT_SOURCE_DIR}/cmake/embed_geomag.cmake)
set(_geomag_out ${CMAKE_CURRENT_BINARY_DIR}/geomag)
add_test(NAME geomag_coefficients_up_to_date
         COMMAND ${CMAKE_COMMAND} -DOUTPUT=${_geomag_out}/up_to_date/geomag_coefficients.cpp
                 -DCOMPARE_WITH=${PROJECT_SOURCE_DIR}/src/core/geomag_coefficients.cpp
                 -P ${_embed_geomag})
add_test(NAME geomag_coefficients_check_detects_difference
         COMMAND ${CMAKE_COMMAND} -DOUTPUT=${_geomag_out}/detects_difference/geomag_coefficients.cpp
                 -DCOMPARE_WITH=${PROJECT_SOURCE_DIR}/src/core/geomag_coefficients.hpp
                 -P ${_embed_geomag})
# (CMake rewraps the messages: any space may be a line break.)
set(_differs "geomag_coefficients.hpp[ \n]+differs[ \n]+from.*cmake -P cmake/embed_geomag.cmake")
set_tests_properties(geomag_coefficients_check_detects_difference PROPERTIES
                     PASS_REGULAR_EXPRESSION "${_differs}")
add_test(NAME geomag_generator_rejects_bad_file
         COMMAND ${CMAKE_COMMAND} -DOUTPUT=${_geomag_out}/rejects_bad_file/geomag_coefficients.cpp
                 -DWMM2025=${CMAKE_CURRENT_SOURCE_DIR}/data/geomag/bad/WMM2025_missing_line.COF
                 -P ${_embed_geomag})
set(_rejects "WMM2025_missing_line.COF:6:[ \n]+expected[ \n]+n=2[ \n]+m=2,[ \n]+got[ \n]+n=3")
set_tests_properties(geomag_generator_rejects_bad_file PROPERTIES
                     PASS_REGULAR_EXPRESSION "${_rejects}[ \n]+m=0")

# The build contract for embedding: magcal's source add_subdirectory()'d into another project with
# io and the CLI off needs nothing but Eigen, and the core also builds without CMake
# (consumer_subdir/run.sh). It builds the core twice itself: two jobs, a longer timeout.
# (A slow test.)
if(MAGCAL_BUILD_SLOW_TESTS)
  add_test(NAME add_subdirectory_consumer
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/consumer_subdir/run.sh ${PROJECT_SOURCE_DIR}
                   ${CMAKE_CURRENT_BINARY_DIR}/consumer_subdir ${CMAKE_CXX_COMPILER}
                   ${MAGCAL_WERROR} "${CMAKE_CXX_COMPILER_LAUNCHER}")
  set_tests_properties(add_subdirectory_consumer PROPERTIES PROCESSORS 2 TIMEOUT 1800
                       LABELS slow)
endif()

# magcal::core on a microcontroller (tests/target/, docs/embedded.md): cross-compiled for a
# Cortex-M4F, run under QEMU (mps2-an386) and compared with the host's double results computed by
# target_host_reference. A slow test (it compiles the core again, for the target); labelled
# target too. Without the toolchain it fails, saying what to install, unless
# MAGCAL_TARGET_TOOLCHAIN_REQUIRED is OFF (then it is left out, with a configure message).
if(MAGCAL_BUILD_SLOW_TESTS)
  option(MAGCAL_TARGET_TOOLCHAIN_REQUIRED
         "Fail the on-target test when arm-none-eabi-gcc or qemu-system-arm is missing" ON)
  find_program(MAGCAL_ARM_NONE_EABI_GCC arm-none-eabi-gcc)
  find_program(MAGCAL_QEMU_SYSTEM_ARM qemu-system-arm)
  if(MAGCAL_ARM_NONE_EABI_GCC AND MAGCAL_QEMU_SYSTEM_ARM)
    add_executable(target_host_reference target/host_reference.cpp)
    target_link_libraries(target_host_reference PRIVATE magcal::core)
    target_compile_options(target_host_reference PRIVATE ${MAGCAL_WARNINGS})
    add_test(NAME target_qemu
             COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/target/run.sh ${PROJECT_SOURCE_DIR}
                     ${CMAKE_CURRENT_BINARY_DIR}/target $<TARGET_FILE:target_host_reference>
                     "${CMAKE_CXX_COMPILER_LAUNCHER}")
    set_tests_properties(target_qemu PROPERTIES PROCESSORS 2 TIMEOUT 1800 LABELS "slow;target")
  elseif(MAGCAL_TARGET_TOOLCHAIN_REQUIRED)
    set(_missing "target_qemu: arm-none-eabi-gcc or qemu-system-arm not found: install"
        "gcc-arm-none-eabi, libnewlib-arm-none-eabi, libstdc++-arm-none-eabi-newlib and"
        "qemu-system-arm (./scripts/setup.sh does), or configure with"
        "-DMAGCAL_TARGET_TOOLCHAIN_REQUIRED=OFF to leave this test out")
    list(JOIN _missing " " _missing)
    add_test(NAME target_qemu COMMAND sh -c "echo '${_missing}'; exit 1")
    set_tests_properties(target_qemu PROPERTIES LABELS "slow;target")
  else()
    message(STATUS "magcal: no on-target test (arm-none-eabi-gcc or qemu-system-arm not found, "
                   "MAGCAL_TARGET_TOOLCHAIN_REQUIRED=OFF)")
  endif()
endif()

# The desktop tier (MAGCAL_BUILD_IO).
if(MAGCAL_BUILD_IO)
  magcal_add_test(test_io
    io/test_sample_reader.cpp
    io/test_ulog_reader.cpp
    io/test_dataflash_reader.cpp
    io/test_calibration_json.cpp
    io/test_atomic_file.cpp
    io/test_simulate.cpp
    io/test_html_report.cpp
    io/test_stream_lines.cpp
    io/test_motioncal_packet.cpp
    io/test_exports.cpp)
  target_link_libraries(test_io PRIVATE magcal::io fmt::fmt)
  # The C header export is compiled and run by a C compiler (io/test_exports.cpp).
  find_program(MAGCAL_TEST_CC NAMES cc gcc clang REQUIRED)
  target_compile_definitions(test_io PRIVATE MAGCAL_TEST_CC="${MAGCAL_TEST_CC}")
  # The report's CSP hash (src/io/sha256.hpp, internal to magcal_io) against FIPS 180-4 vectors.
  target_include_directories(test_io PRIVATE ${PROJECT_SOURCE_DIR}/src/io)

  # The calibration pipeline as a library (magcal::pipeline), against synthetic truths.
  magcal_add_test(test_pipeline pipeline/test_pipeline.cpp)
  target_link_libraries(test_pipeline PRIVATE magcal::pipeline magcal::io)

  # The quality checks in the core (geometry, circle fit, robust loss, uncertainty); it links
  # magcal::io for the simulator's figure-8 motion.
  magcal_add_test(test_quality core/test_quality.cpp)
  target_link_libraries(test_quality PRIVATE magcal::io magcal::core)

  # The real recordings, and the on-device calibrator (core/test_calibrator.cpp) against the
  # simulator's truths, the desktop ml fit and the bundled QMC5883L recording (docs/embedded.md,
  # "The on-device calibrator"); one executable for both.
  magcal_add_test(test_recordings core/test_recordings.cpp core/test_calibrator.cpp)
  target_link_libraries(test_recordings PRIVATE magcal::pipeline magcal::io magcal::core)

  # The fuzz targets (fuzz/) without libFuzzer, over their seeds and regression inputs: a crash
  # the fuzzer once found stays fixed, in the normal and in the sanitizer build.
  foreach(_fuzzer fuzz_sample_reader fuzz_calibration_json fuzz_serial_capture fuzz_ulog_reader
                  fuzz_dataflash_reader)
    add_executable(replay_${_fuzzer} ${PROJECT_SOURCE_DIR}/fuzz/${_fuzzer}.cpp
                                     ${PROJECT_SOURCE_DIR}/fuzz/replay_main.cpp)
    target_link_libraries(replay_${_fuzzer} PRIVATE magcal::io)
  endforeach()
  add_test(NAME replay_fuzz_sample_reader
           COMMAND replay_fuzz_sample_reader ${CMAKE_CURRENT_SOURCE_DIR}/data/reader
                   ${CMAKE_CURRENT_SOURCE_DIR}/bad_input
                   ${PROJECT_SOURCE_DIR}/fuzz/regressions/fuzz_sample_reader)
  add_test(NAME replay_fuzz_serial_capture
           COMMAND replay_fuzz_serial_capture ${CMAKE_CURRENT_SOURCE_DIR}/data/serial
                   ${CMAKE_CURRENT_SOURCE_DIR}/data/reader)
  add_test(NAME replay_fuzz_ulog_reader
           COMMAND replay_fuzz_ulog_reader ${CMAKE_CURRENT_SOURCE_DIR}/data/ulog
                   ${CMAKE_CURRENT_SOURCE_DIR}/data/px4
                   ${PROJECT_SOURCE_DIR}/fuzz/regressions/fuzz_ulog_reader)
  add_test(NAME replay_fuzz_dataflash_reader
           COMMAND replay_fuzz_dataflash_reader ${CMAKE_CURRENT_SOURCE_DIR}/data/dataflash
                   ${PROJECT_SOURCE_DIR}/fuzz/seeds/fuzz_dataflash_reader
                   ${PROJECT_SOURCE_DIR}/fuzz/regressions/fuzz_dataflash_reader)
  add_test(NAME replay_fuzz_calibration_json
           COMMAND replay_fuzz_calibration_json ${CMAKE_CURRENT_SOURCE_DIR}/data/json
                   ${CMAKE_CURRENT_SOURCE_DIR}/bad_input
                   ${PROJECT_SOURCE_DIR}/fuzz/regressions/fuzz_calibration_json)
endif()

# Against the magcal executable (MAGCAL_BUILD_CLI).
if(MAGCAL_BUILD_CLI)
  magcal_add_test(test_quality_cli cli/test_quality_cli.cpp)
  target_compile_definitions(test_quality_cli PRIVATE MAGCAL_EXE="$<TARGET_FILE:magcal>")
  add_dependencies(test_quality_cli magcal)

  # The orientation filter judged on BROAD trials 01 and 32 (issue 19; docs/accuracy.md).
  magcal_add_test(test_ahrs_broad cli/test_ahrs_broad.cpp)
  target_compile_definitions(test_ahrs_broad PRIVATE MAGCAL_EXE="$<TARGET_FILE:magcal>")
  target_link_libraries(test_ahrs_broad PRIVATE magcal::io magcal::core)
  add_dependencies(test_ahrs_broad magcal)

  magcal_add_test(test_cli cli/test_cli.cpp cli/test_output_columns.cpp cli/test_export_cli.cpp
                  cli/test_dataflash_cli.cpp cli/test_log_units_cli.cpp)
  target_compile_definitions(test_cli PRIVATE MAGCAL_EXE="$<TARGET_FILE:magcal>"
                                               MAGCAL_PROJECT_VERSION="${PROJECT_VERSION}")
  # support/poses.hpp; magcal::core for support/dataflash_writer.hpp (the calibration type)
  target_link_libraries(test_cli PRIVATE Eigen3::Eigen magcal::core)
  add_dependencies(test_cli magcal)

  magcal_add_test(test_option_vocabulary cli/test_option_vocabulary.cpp)
  target_compile_definitions(test_option_vocabulary PRIVATE MAGCAL_EXE="$<TARGET_FILE:magcal>")
  target_link_libraries(test_option_vocabulary PRIVATE nlohmann_json::nlohmann_json)
  add_dependencies(test_option_vocabulary magcal)
  # Every suggestion the command line prints, followed on the data that produced it.
  magcal_add_test(test_advice cli/test_advice.cpp)
  target_compile_definitions(test_advice PRIVATE MAGCAL_EXE="$<TARGET_FILE:magcal>")
  add_dependencies(test_advice magcal)

  magcal_add_test(test_report_cli cli/test_report_cli.cpp)
  target_compile_definitions(test_report_cli PRIVATE MAGCAL_EXE="$<TARGET_FILE:magcal>")
  target_link_libraries(test_report_cli PRIVATE nlohmann_json::nlohmann_json)
  add_dependencies(test_report_cli magcal)

  # The report in a real browser (headless Chromium over the DevTools pipe, report/check_report.py):
  # it loads without console errors, draws every plot, fetches nothing. CI installs Chromium
  # (scripts/setup.sh); without it these fail, unless MAGCAL_SKIP_BROWSER_TESTS=1 makes them skip.
  find_package(Python3 COMPONENTS Interpreter REQUIRED)
  set(_report_dir ${CMAKE_CURRENT_BINARY_DIR}/report)
  file(MAKE_DIRECTORY ${_report_dir})
  set(_check ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/report/check_report.py)
  set(_scatter --expect-plot raw-xy:1000 --expect-plot raw-yz:1000 --expect-plot raw-xz:1000
               --expect-plot cal-xy:1000 --expect-plot cal-yz:1000 --expect-plot cal-xz:1000
               --expect-plot residual-histogram:10 --expect-plot norm-series:200)
  add_test(NAME report_render_bundled
           COMMAND $<TARGET_FILE:magcal> report --quiet --units counts
                   ${PROJECT_SOURCE_DIR}/data/qmc5883l-tumble/filtered_raw_data.csv
                   -o ${_report_dir}/bundled.html)
  add_test(NAME report_render_simulated
           COMMAND sh -c "'$<TARGET_FILE:magcal>' simulate --samples 20000 --motion figure8 --outliers-percent 1 --seed 2 -o '${_report_dir}/sim.csv' && '$<TARGET_FILE:magcal>' report --quiet '${_report_dir}/sim.csv' -o '${_report_dir}/sim.html'")
  # BROAD trial 32 (a magnet next to the sensor): a poor verdict whose reasons contain "good".
  add_test(NAME report_render_broad32
           COMMAND $<TARGET_FILE:magcal> report --quiet
                   ${CMAKE_CURRENT_SOURCE_DIR}/data/broad/32_disturbed_attached_magnet_1cm_dec5.csv
                   -o ${_report_dir}/broad32.html)
  set_tests_properties(report_render_bundled PROPERTIES FIXTURES_SETUP report_bundled)
  set_tests_properties(report_render_simulated PROPERTIES FIXTURES_SETUP report_simulated)
  set_tests_properties(report_render_broad32 PROPERTIES FIXTURES_SETUP report_broad32)
  # The verdict badge reads the rating in its colour (good #2e8b57, acceptable #b36b00, poor
  # #c0392b); a mouse and a touch drag turn the 3-D view; the one inline script is allowed by its
  # hash (computed again in Python).
  set(_view --drag-view --check-script-hashes)
  add_test(NAME report_browser_bundled
           COMMAND ${_check} ${_report_dir}/bundled.html ${_scatter} --expect-plot coverage:100
                   ${_view} "--expect-verdict=acceptable:rgb(179, 107, 0)"
                   --screenshot ${_report_dir}/bundled.png)
  set_tests_properties(report_browser_bundled PROPERTIES FIXTURES_REQUIRED report_bundled)
  add_test(NAME report_browser_simulated
           COMMAND ${_check} ${_report_dir}/sim.html ${_scatter} --expect-plot coverage:100
                   --expect-plot heading-series:1000 --expect-plot heading-difference:200
                   ${_view} "--expect-verdict=good:rgb(46, 139, 87)")
  set_tests_properties(report_browser_simulated PROPERTIES FIXTURES_REQUIRED report_simulated)
  add_test(NAME report_browser_broad32
           COMMAND ${_check} ${_report_dir}/broad32.html ${_scatter} --expect-plot coverage:100
                   ${_view} "--expect-verdict=poor:rgb(192, 57, 43)")
  set_tests_properties(report_browser_broad32 PROPERTIES FIXTURES_REQUIRED report_broad32)
  # ... and a script the CSP does not allow (the bundled page with its hash replaced) is caught:
  # the browser refuses it and says so on the console.
  add_test(NAME report_browser_detects_unhashed_script
           COMMAND sh -c "sed \"s/script-src 'sha256-[^']*'/script-src 'sha256-AAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAA='/\" '${_report_dir}/bundled.html' > '${_report_dir}/unhashed.html' && ${Python3_EXECUTABLE} '${CMAKE_CURRENT_SOURCE_DIR}/report/check_report.py' '${_report_dir}/unhashed.html' --expect-failures console")
  set_tests_properties(report_browser_detects_unhashed_script PROPERTIES
                       FIXTURES_REQUIRED report_bundled)
  # The check can fail: a page with an external image, a console error and an exception.
  add_test(NAME report_browser_detects_failures
           COMMAND ${_check} ${CMAKE_CURRENT_SOURCE_DIR}/report/bad_page.html
                   --expect-failures console,exception,network)
  # ... and a fetch the page's Content-Security-Policy blocks is still reported.
  add_test(NAME report_browser_detects_csp_blocked_fetch
           COMMAND ${_check} ${CMAKE_CURRENT_SOURCE_DIR}/report/csp_blocked_page.html
                   --expect-failures console)
  set_tests_properties(report_browser_bundled report_browser_simulated report_browser_broad32
                       report_browser_detects_failures report_browser_detects_csp_blocked_fetch
                       report_browser_detects_unhashed_script
                       PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 120 LABELS browser)

  # The bad-input catalogue (tests/bad_input/cases.tsv) and pipes, against the executable.
  magcal_add_test(test_bad_input cli/test_bad_input.cpp)
  target_compile_definitions(test_bad_input PRIVATE MAGCAL_EXE="$<TARGET_FILE:magcal>"
                             MAGCAL_BAD_INPUT_DIR="${CMAKE_CURRENT_SOURCE_DIR}/bad_input")
  add_dependencies(test_bad_input magcal)

  magcal_add_test(test_faults cli/test_faults.cpp)
  target_compile_definitions(test_faults PRIVATE MAGCAL_EXE="$<TARGET_FILE:magcal>")
  add_dependencies(test_faults magcal)

  # magcal live against a real pseudo-terminal and a real tmux (tests/cli/test_live.cpp).
  magcal_add_test(test_live cli/test_live.cpp)
  target_compile_definitions(test_live PRIVATE MAGCAL_EXE="$<TARGET_FILE:magcal>")
  target_link_libraries(test_live PRIVATE magcal::core nlohmann_json::nlohmann_json util)
  add_dependencies(test_live magcal)
endif()

# The Python module (python/, docs/python.md) with pytest, by the module's interpreter: against
# the CLI on the same files, simulated truths and bad arrays; `magcal batch` against `magcal fit`
# (a few seconds each); the Dask fleet example on 20 simulated logs against their truths and
# `magcal batch` (slow: a LocalCluster).
if(MAGCAL_BUILD_PYTHON AND MAGCAL_BUILD_CLI)
  set(_pytest ${Python3_EXECUTABLE} -m pytest -q -p no:cacheprovider)
  set(_pytest_env PYTHONPATH=${MAGCAL_PYTHON_DIR} MAGCAL_CLI=$<TARGET_FILE:magcal>
                  PYTHONDONTWRITEBYTECODE=1)
  foreach(_file module batch_cli)  # CTest python_module, python_batch_cli
    add_test(NAME python_${_file}
             COMMAND ${_pytest} ${CMAKE_CURRENT_SOURCE_DIR}/python/test_${_file}.py)
    set_tests_properties(python_${_file} PROPERTIES ENVIRONMENT "${_pytest_env}")
  endforeach()
  if(MAGCAL_BUILD_SLOW_TESTS)
    add_test(NAME python_fleet_dask
             COMMAND ${_pytest} ${CMAKE_CURRENT_SOURCE_DIR}/python/test_fleet_dask.py)
    set_tests_properties(python_fleet_dask PROPERTIES ENVIRONMENT "${_pytest_env}" LABELS slow
                         PROCESSORS 2 TIMEOUT 600)
  endif()
endif()

# The build contract: an installed magcal is usable from another project through find_package.
# (A slow test.)
if(MAGCAL_BUILD_IO AND MAGCAL_INSTALL AND MAGCAL_BUILD_SLOW_TESTS)
  add_test(NAME find_package_consumer
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/consumer/run.sh ${PROJECT_BINARY_DIR}
                   ${MAGCAL_BUILD_CLI})
  set_tests_properties(find_package_consumer PROPERTIES LABELS slow)
endif()

# Golden outputs: fit (text and JSON, every method and the main options), apply, heading,
# simulate and the report's figures on the bundled recording and the test data, pinned in
# tests/golden/expected/ (tests/golden/check_golden.py; --update rewrites them, for a deliberate
# change reviewed in the diff).
if(MAGCAL_BUILD_CLI)
  add_test(NAME golden_outputs
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/golden/check_golden.py
                   $<TARGET_FILE:magcal>)

  # The README's demo blocks are what `magcal fit` prints now, exactly (scripts/readme_demo.py;
  # scripts/readme_demo.sh regenerates them). The other two show the check can fail: on the block
  # as it was before the fit's output changed (the diff must name the changed line), and on a
  # README without any block.
  set(_readme_demo ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/scripts/readme_demo.py
                   $<TARGET_FILE:magcal>)
  add_test(NAME readme_demo_up_to_date
           COMMAND ${_readme_demo} ${PROJECT_SOURCE_DIR}/README.md --check)
  set(_stale_out ${CMAKE_CURRENT_BINARY_DIR}/readme_demo_detects_stale.txt)
  add_test(NAME readme_demo_detects_stale
           COMMAND sh -c "'${Python3_EXECUTABLE}' '${PROJECT_SOURCE_DIR}/scripts/readme_demo.py' '$<TARGET_FILE:magcal>' '${CMAKE_CURRENT_SOURCE_DIR}/readme/stale_README.md' --check --root '${PROJECT_SOURCE_DIR}' > '${_stale_out}' 2>&1; status=$?; cat '${_stale_out}'; test $status -eq 1 && grep -q '^-iterations  *4, status converged' '${_stale_out}' && grep -q '^+iterations  *2, status converged' '${_stale_out}' && grep -q '^-soft iron W .* -0.029081 ' '${_stale_out}'")
  set(_missing_out ${CMAKE_CURRENT_BINARY_DIR}/readme_demo_detects_missing_block.txt)
  add_test(NAME readme_demo_detects_missing_block
           COMMAND sh -c "'${Python3_EXECUTABLE}' '${PROJECT_SOURCE_DIR}/scripts/readme_demo.py' '$<TARGET_FILE:magcal>' '${CMAKE_CURRENT_SOURCE_DIR}/readme/no_block_README.md' --check > '${_missing_out}' 2>&1; status=$?; cat '${_missing_out}'; test $status -eq 1 && grep -q 'no_block_README.md holds no demo block' '${_missing_out}'")
endif()
