/* cortexm.ld -- the PIL program's memory on qemu's mps2 boards (an386: Cortex-M4, an500: Cortex-M7): code and
 * constants in SSRAM1 at 0 (4 MB, the board's flash), data, bss and the stack in SSRAM2/3 at 0x20000000. */
MEMORY
{
    FLASH (rx) : ORIGIN = 0x00000000, LENGTH = 4M
    RAM (rwx)  : ORIGIN = 0x20000000, LENGTH = 4M
}
STACK_SIZE = 64K;
ENTRY(reset_handler)
SECTIONS
{
    .vectors : { KEEP(*(.vectors)) } > FLASH
    .text : { *(.text*) *(.rodata*) . = ALIGN(8); } > FLASH
    .ARM.exidx : { *(.ARM.exidx*) } > FLASH
    _sidata = LOADADDR(.data);
    .data : { _sdata = .; *(.data*) . = ALIGN(8); _edata = .; } > RAM AT > FLASH
    .bss (NOLOAD) : { _sbss = .; *(.bss*) *(COMMON) . = ALIGN(8); _ebss = .; } > RAM
    .stack (NOLOAD) : { . = ALIGN(8); _sstack = .; . = . + STACK_SIZE; _estack = .; } > RAM
    end = .; /* no heap: nothing may take memory beyond this (newlib's sbrk is not linked in) */
}
