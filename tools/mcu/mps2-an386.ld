/* tinyq firmware — linker script for QEMU's mps2-an386 (Cortex-M4F): code and constants in
 * the 4 MiB at 0x00000000 (flash of a real part), data, bss and stack in the 4 MiB at
 * 0x20000000. The recorded observation stacks of the demo go to their own section .obs, so
 * arm-none-eabi-size -A shows the model + code flash apart from the test inputs. Big RAM
 * state (the fx training firmware's parameters, gradients and Adam moments) goes to section
 * .psram: QEMU's 16 MiB PSRAM at 0x21000000, not loaded and not zeroed by the start-up. */
ENTRY(tq_reset_handler)

MEMORY
{
    FLASH (rx)  : ORIGIN = 0x00000000, LENGTH = 4M
    RAM   (rwx) : ORIGIN = 0x20000000, LENGTH = 4M
    PSRAM (rw)  : ORIGIN = 0x21000000, LENGTH = 16M
}

SECTIONS
{
    .text : {
        KEEP(*(.vectors))
        *(.text*)
        *(.rodata*)
        . = ALIGN(4);
    } > FLASH
    .ARM.exidx : { *(.ARM.exidx*) } > FLASH
    .obs : { *(.obs*) . = ALIGN(4); } > FLASH
    _etext = .;
    .data : AT(_etext) {
        _sdata = .;
        *(.data*)
        . = ALIGN(4);
        _edata = .;
    } > RAM
    .bss (NOLOAD) : {
        _sbss = .;
        *(.bss*)
        *(COMMON)
        . = ALIGN(8);
        _ebss = .;
    } > RAM
    /* the stack: TQ_MCU_STACK bytes above bss (counted in the RAM budget by mcu-check) */
    .stack (NOLOAD) : {
        . = ALIGN(8);
        _sstack = .;
        . = . + TQ_MCU_STACK;
        _estack = .;
    } > RAM
    .psram (NOLOAD) : {
        . = ALIGN(8);
        *(.psram*)
        . = ALIGN(8);
    } > PSRAM
    end = _estack; /* heap start for newlib's sbrk (the f32 demo's printf) */
    _end = end;
}
