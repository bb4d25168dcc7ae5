# Examples build and run in CI (each is also a CTest test that checks its own result). Those here
# use magcal::core only and build in every configuration; one that needs magcal::io goes in an
# if(MAGCAL_BUILD_IO) block.
add_executable(example_streaming_calibration streaming_calibration.cpp)
target_link_libraries(example_streaming_calibration PRIVATE magcal::core)
target_compile_options(example_streaming_calibration PRIVATE ${MAGCAL_WARNINGS})
if(MAGCAL_BUILD_TESTS)
  add_test(NAME example_streaming_calibration COMMAND example_streaming_calibration)
endif()
