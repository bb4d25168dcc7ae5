# The on-target programs: magcal::core cross-compiled for a Cortex-M4F and run under QEMU
# (mps2-an386). A project of its own, configured with cmake/arm-none-eabi-cortex-m4f.cmake;
# tests/target/run.sh configures, builds and runs it (the CTest test target_qemu).
#
# It takes magcal in as a firmware project would: add_subdirectory with the desktop tier off,
# linking magcal::core (Eigen is the one dependency, docs/embedded.md).
cmake_minimum_required(VERSION 3.20)
project(magcal_target LANGUAGES C CXX)

set(MAGCAL_SOURCE_DIR ${CMAKE_CURRENT_SOURCE_DIR}/../.. CACHE PATH "magcal's source tree")
set(MAGCAL_BUILD_IO OFF)
set(MAGCAL_BUILD_CLI OFF)
set(MAGCAL_BUILD_TESTS OFF)
set(MAGCAL_BUILD_EXAMPLES OFF)
set(MAGCAL_BUILD_BENCH OFF)
set(MAGCAL_INSTALL OFF)
set(MAGCAL_WERROR ON)  # the core compiles for the target without a warning
add_subdirectory(${MAGCAL_SOURCE_DIR} magcal EXCLUDE_FROM_ALL)

# The machine: vector table, reset handler, semihosting, counter, stack painting.
add_library(target_support STATIC startup.c)
target_include_directories(target_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_options(target_support PRIVATE -Wall -Wextra -Werror)
set(MAGCAL_TARGET_LINKER_SCRIPT ${CMAKE_CURRENT_SOURCE_DIR}/mps2_an386.ld)

# magcal_target_program(<name> <source>...): <name>.elf linked with the startup and the linker
# script, with a map file; -u _printf_float lets newlib-nano's printf print floats.
function(magcal_target_program name)
  add_executable(${name} ${ARGN})
  set_target_properties(${name} PROPERTIES SUFFIX .elf)
  target_link_libraries(${name} PRIVATE target_support)
  target_compile_features(${name} PRIVATE cxx_std_20)
  target_compile_options(${name} PRIVATE -Wall -Wextra -Werror)
  target_link_options(${name} PRIVATE -T${MAGCAL_TARGET_LINKER_SCRIPT}
                      -Wl,-Map=$<TARGET_FILE_DIR:${name}>/${name}.map)
  set_target_properties(${name} PROPERTIES LINK_DEPENDS ${MAGCAL_TARGET_LINKER_SCRIPT})
endfunction()

magcal_target_program(core_on_target core_on_target.cpp)
target_link_libraries(core_on_target PRIVATE magcal::core)
target_link_options(core_on_target PRIVATE -u _printf_float)

# The size examples (size_example.cpp): size_<parts> links the parts named (docs/embedded.md).
foreach(_parts startup calibrator calibrator_heading calibrator_ml calibrator_ml_heading
               calibrator_ml_heading_geomag)
  magcal_target_program(size_${_parts} size_example.cpp)
  target_link_libraries(size_${_parts} PRIVATE magcal::core)
  foreach(_part CALIBRATOR ML HEADING GEOMAG)
    string(TOLOWER ${_part} _name)
    if(_parts MATCHES "${_name}")
      target_compile_definitions(size_${_parts} PRIVATE MAGCAL_SIZE_${_part}=1)
    else()
      target_compile_definitions(size_${_parts} PRIVATE MAGCAL_SIZE_${_part}=0)
    endif()
  endforeach()
endforeach()

magcal_target_program(calibrator_on_target calibrator_on_target.cpp)
target_link_libraries(calibrator_on_target PRIVATE magcal::core)
target_link_options(calibrator_on_target PRIVATE -u _printf_float)

# The C API's C99 test program (tests/capi/test_capi.c, also run on the host as capi_c99_program),
# compiled as strictly as there; its printf goes to semihosting through startup.c's _write.
magcal_target_program(test_capi_c ${MAGCAL_SOURCE_DIR}/tests/capi/test_capi.c)
set_target_properties(test_capi_c PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF
                                             LINKER_LANGUAGE CXX)
target_compile_options(test_capi_c PRIVATE -std=c99 -Wall -Wextra -Werror -pedantic)
target_link_libraries(test_capi_c PRIVATE magcal::capi m)
target_link_options(test_capi_c PRIVATE -u _printf_float)
