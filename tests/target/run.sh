#!/usr/bin/env bash
# The on-target test (CTest: target_qemu, labels slow and target): configures tests/target/ with
# the Cortex-M4F toolchain file, builds the programs (magcal::core cross-compiled, the size
# examples), runs each under QEMU's mps2-an386 with semihosting and a deterministic instruction
# count (-icount shift=6), compares the core's results with the host's double reference
# (HOST_REFERENCE, tests/target/host_reference.cpp) and prints the programs' sizes.
#
#   run.sh MAGCAL_SOURCE_DIR WORK_DIR HOST_REFERENCE [COMPILER_LAUNCHER]
#
# WORK_DIR keeps the build and every program's output (WORK_DIR/<program>.out) for a look after
# a failure. Missing tools fail the test with what to install.
set -euo pipefail
src=$(cd "$1" && pwd)
work=$2
host_reference=$3
launcher=${4:-}
for tool in arm-none-eabi-gcc arm-none-eabi-g++ arm-none-eabi-size qemu-system-arm; do
  if ! command -v "$tool" > /dev/null; then
    echo "target: $tool not found: install gcc-arm-none-eabi, libnewlib-arm-none-eabi," \
      "libstdc++-arm-none-eabi-newlib and qemu-system-arm (./scripts/setup.sh does)"
    exit 1
  fi
done
mkdir -p "$work"
launcher_args=()
if [ -n "$launcher" ]; then
  launcher_args=(-DCMAKE_C_COMPILER_LAUNCHER="$launcher" -DCMAKE_CXX_COMPILER_LAUNCHER="$launcher")
fi
# -O2, not -Os: measured on this target (docs/embedded.md), -O2 costs about 2 % more flash and
# halves the instructions per call (at -Os, Eigen's small fixed-size loops are not unrolled).
cmake -S "$src/tests/target" -B "$work/build" -DCMAKE_BUILD_TYPE=Release \
  -DCMAKE_C_FLAGS_RELEASE="-O2 -DNDEBUG" -DCMAKE_CXX_FLAGS_RELEASE="-O2 -DNDEBUG" \
  -DCMAKE_TOOLCHAIN_FILE="$src/cmake/arm-none-eabi-cortex-m4f.cmake" "${launcher_args[@]}" \
  > "$work/configure.log" 2>&1 || { cat "$work/configure.log"; echo "target: configure failed"; exit 1; }
cmake --build "$work/build" -j2 > "$work/build.log" 2>&1 ||
  { cat "$work/build.log"; echo "target: build failed"; exit 1; }

# run_on_qemu PROGRAM: runs WORK_DIR/build/PROGRAM.elf, its semihosting output into
# WORK_DIR/PROGRAM.out; fails on a non-zero exit status or after 300 s.
run_on_qemu() {
  local status=0
  rm -f "$work/$1.out"
  timeout 300 qemu-system-arm -M mps2-an386 -nographic -monitor none -serial none \
    -chardev file,id=semihosting,path="$work/$1.out" \
    -semihosting-config enable=on,target=native,chardev=semihosting \
    -icount shift=6 -kernel "$work/build/$1.elf" || status=$?
  if ((status != 0)); then
    cat "$work/$1.out"
    echo "target: $1 exited with status $status under QEMU (124: timed out)"
    return 1
  fi
}

run_on_qemu core_on_target
"$host_reference" core "$work/core_on_target.out"
run_on_qemu calibrator_on_target
"$host_reference" calibrator "$work/calibrator_on_target.out"
run_on_qemu test_capi_c  # the C API's C99 program: its exit status is its verdict
cat "$work/test_capi_c.out"

echo "target: sizes (arm-none-eabi-size, bytes; RAM = data + bss, without the stack)"
(cd "$work/build" && arm-none-eabi-size ./*.elf)
