find_package(benchmark REQUIRED)

# Google Benchmark targets: figures go to docs/performance.md (never timed tests).
add_executable(bench_fitters bench_fitters.cpp)
target_link_libraries(bench_fitters PRIVATE magcal::pipeline magcal::core magcal::io
                                            benchmark::benchmark)

# Writes a synthetic recording with known truth for the end-to-end timing script.
add_executable(make_synthetic make_synthetic.cpp)
target_link_libraries(make_synthetic PRIVATE magcal::core fmt::fmt)

# Accuracy of every method against the truth and the Cramer-Rao bound, and on the real
# recordings: writes docs/accuracy.md (scripts/accuracy.sh). Runs the methods through the pipeline,
# as `magcal fit` does.
add_executable(accuracy accuracy.cpp)
target_link_libraries(accuracy PRIVATE magcal::pipeline magcal::core magcal::io fmt::fmt
                                       nlohmann_json::nlohmann_json)

# The log readers (ULog, and the formats that follow) against the CSV reader on the same samples,
# in the same run: MB/s and samples/s (docs/performance.md, "Readers").
add_executable(bench_readers bench_readers.cpp)
target_link_libraries(bench_readers PRIVATE magcal::io benchmark::benchmark)
# One update of the orientation filter against the per-sample compass (docs/ahrs.md).
add_executable(bench_ahrs bench_ahrs.cpp)
target_link_libraries(bench_ahrs PRIVATE magcal::core benchmark::benchmark)
