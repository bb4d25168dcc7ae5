#!/usr/bin/env bash
# The whole test suite under AddressSanitizer + UndefinedBehaviorSanitizer (g++), in build-asan/.
# Any sanitizer report fails the run: UBSan does not recover, ASan stops at the first error, and
# LeakSanitizer (part of ASan) fails a test that leaks.
#
# Not run here: find_package_consumer (it installs this build and links a consumer without the
# sanitizer runtime; the normal suite runs it) and add_subdirectory_consumer (it builds the core
# twice in a project of its own, without the sanitizer flags: it would only repeat the normal
# suite's run; .ci/run runs both in scripts/test_slow.sh), and target_qemu (it cross-compiles
# the core for the Cortex-M4F and runs it under QEMU: nothing of it is sanitized; test_slow.sh
# runs it). Everything else runs, the slow
# test_core_no_malloc included: EIGEN_RUNTIME_NO_MALLOC traps inside Eigen's own allocator, before
# ASan's malloc.
#
# -g1 (line tables, no variable or type info): the reports still name function, file and line,
# and the build of the Eigen-heavy sources is markedly cheaper than with -g.
set -euo pipefail
cd "$(dirname "$0")/.."
flags="-O1 -g1 -fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer"
mkdir -p build-asan
cmake -S . -B build-asan -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="$flags" \
  -DCMAKE_EXE_LINKER_FLAGS="-fsanitize=address,undefined" \
  -DMAGCAL_BUILD_TESTS=ON -DMAGCAL_BUILD_SLOW_TESTS=ON -DMAGCAL_BUILD_BENCH=OFF \
  -DMAGCAL_BUILD_EXAMPLES=ON -DMAGCAL_BUILD_PYTHON=OFF \
  -DMAGCAL_INSTALL=OFF > build-asan/configure.log 2>&1 ||
  { cat build-asan/configure.log; exit 1; }
cmake --build build-asan -j2
export ASAN_OPTIONS="detect_leaks=1:abort_on_error=1:strict_string_checks=1:detect_stack_use_after_return=1"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
./scripts/run_ctest.sh build-asan -j2 --timeout 1200 -E "^(add_subdirectory_consumer|target_qemu)$"
