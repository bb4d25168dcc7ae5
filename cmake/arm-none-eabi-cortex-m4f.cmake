# CMake toolchain file: bare-metal Cortex-M4F (ARMv7E-M with the single-precision FPU), GCC
# arm-none-eabi with newlib-nano (Debian: gcc-arm-none-eabi, libnewlib-arm-none-eabi,
# libstdc++-arm-none-eabi-newlib; scripts/setup.sh installs them).
#
#   cmake -S tests/target -B build-target \
#     -DCMAKE_TOOLCHAIN_FILE=cmake/arm-none-eabi-cortex-m4f.cmake -DCMAKE_BUILD_TYPE=Release \
#     -DCMAKE_C_FLAGS_RELEASE="-O2 -DNDEBUG" -DCMAKE_CXX_FLAGS_RELEASE="-O2 -DNDEBUG"
#
# -O2 is the measured choice (docs/embedded.md, "Measured on the Cortex-M4F"): about 2 % more
# flash than -Os and about half the instructions per call.
#
# Flags: -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16 (float in FPU registers and
# instructions; double is software floating point on this FPU), C++ without exceptions, RTTI or
# thread-safe statics (the firmware tier's contract, docs/architecture.md), every function and
# object in its own section so that --gc-sections drops what a program does not call. Linking:
# newlib-nano (--specs=nano.specs) and no start files: the program brings its own vector table,
# reset handler and linker script (tests/target/startup.c, tests/target/mps2_an386.ld).
# --specs=nosys.specs gives newlib's system calls (_write, _sbrk, ...) stubs that fail: formatting
# with snprintf references them, and a program that should print does it another way
# (semihosting, a UART); nothing in magcal::core calls them.
set(CMAKE_SYSTEM_NAME Generic)
set(CMAKE_SYSTEM_PROCESSOR arm)

set(CMAKE_C_COMPILER arm-none-eabi-gcc)
set(CMAKE_CXX_COMPILER arm-none-eabi-g++)
set(CMAKE_ASM_COMPILER arm-none-eabi-gcc)
set(CMAKE_OBJCOPY arm-none-eabi-objcopy)
set(CMAKE_SIZE arm-none-eabi-size)
# A test program cannot link without the project's startup and linker script.
set(CMAKE_TRY_COMPILE_TARGET_TYPE STATIC_LIBRARY)

set(MAGCAL_M4F_FLAGS "-mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16")
set(CMAKE_C_FLAGS_INIT "${MAGCAL_M4F_FLAGS} -ffunction-sections -fdata-sections")
# -Wno-psabi: GCC notes that passing some aggregates changed ABI in GCC 7.1; everything here is
# built by one compiler.
set(CMAKE_CXX_FLAGS_INIT
    "${MAGCAL_M4F_FLAGS} -ffunction-sections -fdata-sections -fno-exceptions -fno-rtti -fno-threadsafe-statics -Wno-psabi")
set(CMAKE_ASM_FLAGS_INIT "${MAGCAL_M4F_FLAGS}")
set(CMAKE_EXE_LINKER_FLAGS_INIT "${MAGCAL_M4F_FLAGS} --specs=nano.specs --specs=nosys.specs -nostartfiles -Wl,--gc-sections")

# Programs (the host's cmake, python) from the host; libraries and headers from the toolchain's
# sysroot, except packages (Eigen's CMake package, header-only, is the host's).
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE BOTH)
