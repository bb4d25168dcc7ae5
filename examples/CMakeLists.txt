# Examples build and run in CI (each is also a CTest test that checks its own result). Those here
# use magcal::core only and build in every configuration; one that needs magcal::io goes in an
# if(MAGCAL_BUILD_IO) block.
add_executable(example_streaming_calibration streaming_calibration.cpp)
target_link_libraries(example_streaming_calibration PRIVATE magcal::core)
target_compile_options(example_streaming_calibration PRIVATE ${MAGCAL_WARNINGS})
if(MAGCAL_BUILD_TESTS)
  add_test(NAME example_streaming_calibration COMMAND example_streaming_calibration)
endif()

if(MAGCAL_BUILD_IO)
  add_executable(example_batch_fit batch_fit.cpp)
  target_link_libraries(example_batch_fit PRIVATE magcal::pipeline)
  target_compile_options(example_batch_fit PRIVATE ${MAGCAL_WARNINGS})
  if(MAGCAL_BUILD_TESTS)
    # The bundled recording's hard iron, as the README states it (b = [6194.22, 248.777, ...]).
    add_test(NAME example_batch_fit
             COMMAND example_batch_fit ${PROJECT_SOURCE_DIR}/data/qmc5883l-tumble/filtered_raw_data.csv)
    set_tests_properties(example_batch_fit PROPERTIES
      PASS_REGULAR_EXPRESSION "\"hard_iron\": \\[6194\\.2[0-9]*, 248\\.7[0-9]*, 3479\\.2[0-9]*\\]")
  endif()
endif()
