#!/usr/bin/env bash
# Check the formatting first (fails fast, before any build); set up, build everything (library,
# CLI, tests, benchmarks) with warnings as errors (MAGCAL_WERROR), and run the whole test suite; then the suite again under AddressSanitizer +
# UndefinedBehaviorSanitizer, and the fuzzers.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/check_format.sh
./scripts/setup.sh -DMAGCAL_BUILD_TESTS=ON -DMAGCAL_BUILD_BENCH=ON -DMAGCAL_WERROR=ON
(cd build && ctest --output-on-failure -j2 --timeout 600)
# The same suite under ASan + UBSan, then 60 s of fuzzing per reader (docs/reliability.md).
./scripts/sanitize.sh
./scripts/fuzz.sh 60
