/* startup.c - vector table, reset handler and the machine support of target_support.h for QEMU's
 * mps2-an386 (Cortex-M4F). No vendor start files: the reset handler copies .data from its load
 * address, zeroes .bss, enables the FPU, runs the static constructors, calls main() and ends the
 * emulation with main's return value as exit status (semihosting). Faults print their name and
 * exit with status 3, so that a crash cannot hang the test. */
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>

#include "target_support.h"

extern uint32_t __data_start, __data_end, __data_load, __bss_start, __bss_end;
extern uint32_t __stack_top, __stack_limit;
extern void (*__preinit_array_start[])(void), (*__preinit_array_end[])(void);
extern void (*__init_array_start[])(void), (*__init_array_end[])(void);
int main(void);

void magcal_reset_handler(void) __attribute__((noreturn));

void magcal_reset_handler(void) {
  /* CPACR (0xE000ED88): full access to coprocessors 10 and 11, the FPU. Before any code that may
   * use a floating-point register. */
  volatile uint32_t* const cpacr = (volatile uint32_t*)0xE000ED88u;
  *cpacr |= 0xFu << 20;
  __asm volatile("dsb\n\tisb" ::: "memory");
  const uint32_t* from = &__data_load;
  for (uint32_t* to = &__data_start; to < &__data_end;) *to++ = *from++;
  for (uint32_t* to = &__bss_start; to < &__bss_end;) *to++ = 0;
  for (void (**f)(void) = __preinit_array_start; f < __preinit_array_end; ++f) (*f)();
  for (void (**f)(void) = __init_array_start; f < __init_array_end; ++f) (*f)();
  target_exit(main());
}

static void fault(const char* name) {
  target_write(name);
  target_exit(3);
}
static void nmi_handler(void) {
  fault("target: NMI\n");
}
static void hard_fault_handler(void) {
  fault("target: HardFault\n");
}
static void mem_manage_handler(void) {
  fault("target: MemManage fault\n");
}
static void bus_fault_handler(void) {
  fault("target: BusFault\n");
}
static void usage_fault_handler(void) {
  fault("target: UsageFault\n");
}
static void unexpected_handler(void) {
  fault("target: unexpected exception\n");
}

typedef void (*vector_t)(void);
__attribute__((section(".vectors"), used)) static const vector_t vectors[16] = {
    (vector_t)&__stack_top,
    magcal_reset_handler,
    nmi_handler,
    hard_fault_handler,
    mem_manage_handler,
    bus_fault_handler,
    usage_fault_handler,
    0,
    0,
    0,
    0,
    unexpected_handler, /* SVCall */
    unexpected_handler, /* DebugMonitor */
    0,
    unexpected_handler, /* PendSV */
    unexpected_handler, /* SysTick */
};

/* ---- semihosting ---------------------------------------------------------------------------- */
static uint32_t semihost(uint32_t operation, const void* argument) {
  register uint32_t r0 __asm("r0") = operation;
  register const void* r1 __asm("r1") = argument;
  __asm volatile("bkpt 0xAB" : "+r"(r0) : "r"(r1) : "memory");
  return r0;
}

void target_write(const char* text) {
  (void)semihost(0x04u /* SYS_WRITE0 */, text);
}

/* newlib's write system call for standard output and error (printf from a program such as
 * tests/capi/test_capi.c): SYS_WRITE0 of NUL-terminated pieces. Other descriptors: an error. */
int _write(int fd, const char* data, int length);
int _write(int fd, const char* data, int length) {
  if (fd != 1 && fd != 2) return -1;
  char piece[65];
  for (int at = 0; at < length;) {
    int n = 0;
    while (n < 64 && at < length) piece[n++] = data[at++];
    piece[n] = '\0';
    target_write(piece);
  }
  return length;
}

void target_printf(const char* format, ...) {
  char line[256];
  va_list args;
  va_start(args, format);
  vsnprintf(line, sizeof line, format, args);
  va_end(args);
  target_write(line);
}

void target_exit(int status) {
  /* SYS_EXIT_EXTENDED: {reason ADP_Stopped_ApplicationExit, exit status}. */
  const uint32_t block[2] = {0x20026u, (uint32_t)status};
  (void)semihost(0x20u, block);
  for (;;) {
  }
}

/* ---- CMSDK timer 0 --------------------------------------------------------------------------- */
#define TIMER0_CTRL (*(volatile uint32_t*)0x40000000u)
#define TIMER0_VALUE (*(volatile uint32_t*)0x40000004u)
#define TIMER0_RELOAD (*(volatile uint32_t*)0x40000008u)

void target_counter_start(void) {
  TIMER0_CTRL = 0;
  TIMER0_RELOAD = 0xFFFFFFFFu;
  TIMER0_VALUE = 0xFFFFFFFFu;
  TIMER0_CTRL = 1; /* enable, system clock, no interrupt */
}

uint32_t target_counter_ticks(void) {
  return 0xFFFFFFFFu - TIMER0_VALUE;
}

uint32_t target_ticks_to_instructions(uint32_t ticks) {
  return (uint32_t)(((uint64_t)ticks * 5u + 4u) / 8u);
}

/* ---- stack painting ------------------------------------------------------------------------- */
#define STACK_PATTERN 0xC5C5C5C5u

__attribute__((noinline)) void target_stack_paint(void) {
  uint32_t* sp;
  __asm volatile("mov %0, sp" : "=r"(sp));
  /* Leave 64 bytes below this frame alone (it is in use while the loop runs). */
  for (uint32_t* p = &__stack_limit; p < sp - 16; ++p) *p = STACK_PATTERN;
}

uint32_t target_stack_used(void) {
  const uint32_t* p = &__stack_limit;
  while (p < &__stack_top && *p == STACK_PATTERN) ++p;
  return (uint32_t)((const char*)&__stack_top - (const char*)p);
}

uint32_t target_stack_depth(void) {
  const char* sp;
  __asm volatile("mov %0, sp" : "=r"(sp));
  return (uint32_t)((const char*)&__stack_top - sp);
}
