# libFuzzer targets for the readers (MAGCAL_BUILD_FUZZERS=ON, clang only; scripts/fuzz.sh builds
# and runs them; docs/reliability.md). Each target compiles its reader's source itself with the
# fuzzer's coverage instrumentation and ASan + UBSan; the core it includes is header-only here.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "MAGCAL_BUILD_FUZZERS needs clang (libFuzzer): configure with "
                      "-DCMAKE_CXX_COMPILER=clang++")
endif()
if(NOT MAGCAL_BUILD_IO)
  message(FATAL_ERROR "MAGCAL_BUILD_FUZZERS needs MAGCAL_BUILD_IO=ON (the readers, fmt, nlohmann-json)")
endif()

set(_magcal_fuzz_flags -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined
                       -fno-omit-frame-pointer)

function(magcal_add_fuzzer name)
  list(TRANSFORM ARGN PREPEND ${PROJECT_SOURCE_DIR}/ OUTPUT_VARIABLE _sources)
  add_executable(${name} ${name}.cpp ${_sources})
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/include)
  target_link_libraries(${name} PRIVATE Eigen3::Eigen fmt::fmt nlohmann_json::nlohmann_json)
  target_compile_features(${name} PRIVATE cxx_std_20)
  target_compile_options(${name} PRIVATE ${_magcal_fuzz_flags})
  target_link_options(${name} PRIVATE ${_magcal_fuzz_flags})
endfunction()

magcal_add_fuzzer(fuzz_sample_reader src/io/sample_reader.cpp src/io/text_fields.cpp
                  src/io/header_columns.cpp src/io/axis_remap.cpp src/io/bulk_reader_posix.cpp)
magcal_add_fuzzer(fuzz_calibration_json src/io/calibration_json.cpp src/io/axis_remap.cpp
                  src/io/text_fields.cpp)
magcal_add_fuzzer(fuzz_serial_capture src/io/serial_capture.cpp src/io/stream_lines.cpp
                  src/io/text_fields.cpp src/io/header_columns.cpp src/io/axis_remap.cpp
                  src/io/sample_reader.cpp src/io/bulk_reader_posix.cpp)
magcal_add_fuzzer(fuzz_ulog_reader src/io/ulog_reader.cpp)
magcal_add_fuzzer(fuzz_dataflash_reader src/io/dataflash_reader.cpp)
