/* Linker script for QEMU's mps2-an386 machine (Arm MPS2 FPGA board with the AN386 image: a
 * Cortex-M4 with FPU). Its memory map: 4 MiB of ZBT SSRAM at 0x00000000, which here plays the
 * part of flash (code, constants, the initial values of .data), and 4 MiB at 0x20000000 for
 * data. A real Cortex-M4F part has far less: what the programs need is in docs/embedded.md.
 *
 * Layout: the vector table first (the core reads the initial stack pointer and the reset vector
 * from address 0), then code and read-only data, the init arrays (static constructors, run by
 * startup.c), then the load image of .data. In RAM: .data, .bss, and the stack at the top of RAM,
 * growing down into a region of STACK_SIZE bytes that startup.c paints to measure its depth.
 * The stack is no section, so that arm-none-eabi-size's data + bss is the program's own RAM. */
ENTRY(magcal_reset_handler)

STACK_SIZE = 0x10000;

MEMORY
{
  FLASH (rx)  : ORIGIN = 0x00000000, LENGTH = 4M
  RAM   (rwx) : ORIGIN = 0x20000000, LENGTH = 4M
}

SECTIONS
{
  .text :
  {
    KEEP(*(.vectors))
    *(.text .text.*)
    *(.rodata .rodata.*)
    . = ALIGN(4);
  } > FLASH

  .ARM.extab : { *(.ARM.extab* .gnu.linkonce.armextab.*) } > FLASH
  .ARM.exidx :
  {
    __exidx_start = .;
    *(.ARM.exidx* .gnu.linkonce.armexidx.*)
    __exidx_end = .;
  } > FLASH

  .init_array :
  {
    . = ALIGN(4);
    __preinit_array_start = .;
    KEEP(*(.preinit_array))
    __preinit_array_end = .;
    __init_array_start = .;
    KEEP(*(SORT(.init_array.*)))
    KEEP(*(.init_array))
    __init_array_end = .;
  } > FLASH

  .data :
  {
    . = ALIGN(4);
    __data_start = .;
    *(.data .data.*)
    . = ALIGN(4);
    __data_end = .;
  } > RAM AT > FLASH
  __data_load = LOADADDR(.data);

  .bss (NOLOAD) :
  {
    . = ALIGN(4);
    __bss_start = .;
    *(.bss .bss.*)
    *(COMMON)
    . = ALIGN(8);
    __bss_end = .;
    end = .;  /* newlib's _sbrk would start the heap here; the programs use no heap */
  } > RAM

  __stack_top = ORIGIN(RAM) + LENGTH(RAM);
  __stack_limit = __stack_top - STACK_SIZE;
  ASSERT(__bss_end <= __stack_limit, "RAM overflow: .data + .bss run into the stack")
}
