/* STM32F405xG: 1 MiB flash at 0x0800 0000, 128 KiB SRAM at 0x2000 0000 (SRAM1 + SRAM2; the 64 KiB
 * CCM is not used). QEMU's netduinoplus2 has 192 KiB of SRAM there, so the same image runs on both;
 * the QEMU board reads its launch parameters above 128 KiB (port/qemu/board.c). */
ENTRY(Reset_Handler)

MEMORY
{
    FLASH (rx) : ORIGIN = 0x08000000, LENGTH = 1024K
    RAM (rwx)  : ORIGIN = 0x20000000, LENGTH = DEFINED(RAM_SIZE) ? RAM_SIZE : 128K
}

_estack = ORIGIN(RAM) + LENGTH(RAM);
STACK_MIN = DEFINED(STACK_MIN) ? STACK_MIN : 8K;

SECTIONS
{
    .isr_vector : { KEEP(*(.isr_vector)) } > FLASH
    .text : {
        *(.text .text.*)
        *(.rodata .rodata.*)
        . = ALIGN(4);
    } > FLASH
    .ARM.extab : { *(.ARM.extab* .gnu.linkonce.armextab.*) } > FLASH
    .ARM.exidx : { *(.ARM.exidx* .gnu.linkonce.armexidx.*) } > FLASH
    /* newlib's init/fini arrays (unused by the firmware; the semihosted tests' libc may have some) */
    .preinit_array : {
        PROVIDE_HIDDEN(__preinit_array_start = .);
        KEEP(*(.preinit_array*))
        PROVIDE_HIDDEN(__preinit_array_end = .);
    } > FLASH
    .init_array : {
        PROVIDE_HIDDEN(__init_array_start = .);
        KEEP(*(.init_array*))
        PROVIDE_HIDDEN(__init_array_end = .);
    } > FLASH
    .fini_array : {
        PROVIDE_HIDDEN(__fini_array_start = .);
        KEEP(*(.fini_array*))
        PROVIDE_HIDDEN(__fini_array_end = .);
    } > FLASH

    _sidata = LOADADDR(.data);
    .data : {
        . = ALIGN(4);
        _sdata = .;
        *(.data .data.*)
        . = ALIGN(4);
        _edata = .;
    } > RAM AT > FLASH

    /* NOLOAD: zeroed by Reset_Handler, not loaded (QEMU's loader would reject writes into
     * flash-backed addresses otherwise). */
    .bss (NOLOAD) : {
        . = ALIGN(4);
        _sbss = .;
        *(.bss .bss.*)
        *(COMMON)
        . = ALIGN(4);
        _ebss = .;
    } > RAM
    PROVIDE(end = _ebss); /* newlib's heap start (semihosted tests only) */

    /* Fails the link when less than STACK_MIN is left between .bss and the top of RAM. */
    .stack_reserve (NOLOAD) : { . = ALIGN(8); . = . + STACK_MIN; } > RAM
}
