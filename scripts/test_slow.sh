#!/usr/bin/env bash
# What ./scripts/test.sh leaves out of the normal build, in the same build/ (run it after
# test.sh; .ci/run does): turns on the slow tests (MAGCAL_BUILD_SLOW_TESTS) and the benchmarks
# (MAGCAL_BUILD_BENCH, which bench/ and scripts/accuracy.sh need), builds what that adds -- the
# core compiled strictly (-fno-exceptions -fno-rtti, with Eigen's allocation trapped), bench/ --
# and runs the tests labelled slow: test_core_no_malloc's cases, add_subdirectory_consumer (the
# core built twice more, in a project of its own and without CMake), find_package_consumer
# (this build installed and used by another project) and target_qemu (the core cross-compiled for
# a Cortex-M4F and run under QEMU against the host's results; docs/embedded.md).
set -euo pipefail
cd "$(dirname "$0")/.."
if [ ! -f build/CMakeCache.txt ]; then
  echo "test_slow: build/ is not configured; run ./scripts/test.sh first" >&2
  exit 1
fi
cmake -S . -B build -DMAGCAL_BUILD_TESTS=ON -DMAGCAL_BUILD_SLOW_TESTS=ON -DMAGCAL_BUILD_BENCH=ON \
  > build-configure-slow.log 2>&1 || { cat build-configure-slow.log; exit 1; }
cmake --build build -j2
./scripts/run_ctest.sh build -j2 --timeout 1800 -L slow
