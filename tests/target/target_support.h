/* target_support.h - what the on-target programs need from the bare machine (QEMU mps2-an386,
 * Cortex-M4F): output and the exit code by semihosting, an instruction counter on the CMSDK
 * timer, and the depth of the stack by painting. C99 and C++. */
#ifndef MAGCAL_TARGET_SUPPORT_H
#define MAGCAL_TARGET_SUPPORT_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Semihosting (Arm's "Semihosting for AArch32 and AArch64", bkpt 0xAB on M-profile):
 * SYS_WRITE0 writes a NUL-terminated string to the host's standard output (QEMU:
 * -semihosting-config enable=on,target=native); SYS_EXIT_EXTENDED stops the machine with the
 * given exit status, which becomes qemu-system-arm's own. */
void target_write(const char* text);
/* Formats like printf into a 256-byte buffer and writes it (truncated beyond that). */
void target_printf(const char* format, ...) __attribute__((format(printf, 1, 2)));
void target_exit(int status) __attribute__((noreturn));

/* Instructions executed, from CMSDK timer 0 (0x40000000, 25 MHz) under -icount shift=6: QEMU
 * then advances virtual time by 2^6 = 64 ns per instruction, and a timer tick is 40 ns, so
 * instructions = ticks * 5 / 8 (checked by the programs' calibration loop, docs/embedded.md).
 * target_counter_start() restarts the down-counter; target_counter_ticks() reads the ticks
 * since. Wraps after 2^32 ticks (2.7e9 instructions). */
void target_counter_start(void);
uint32_t target_counter_ticks(void);
/* Ticks to instructions: ticks * 5 / 8, rounded. */
uint32_t target_ticks_to_instructions(uint32_t ticks);

/* Stack painting: target_stack_paint() fills the unused stack below the caller's frame with a
 * pattern; target_stack_used() returns the bytes from the top of the stack to the deepest word
 * that lost the pattern (the deepest point reached since the paint, the caller's own frames
 * included). */
void target_stack_paint(void);
uint32_t target_stack_used(void);
/* Bytes from the top of the stack to the current stack pointer. */
uint32_t target_stack_depth(void);

#ifdef __cplusplus
}
#endif

#endif
