#!/usr/bin/env bash
# Set up, build everything (library, CLI, tests, benchmarks), and run the whole test suite.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/setup.sh -DMAGCAL_BUILD_TESTS=ON -DMAGCAL_BUILD_BENCH=ON
cd build
ctest --output-on-failure -j2 --timeout 600
