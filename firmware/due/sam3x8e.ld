/* sam3x8e.ld - the Arduino Due's SAM3X8E memory for the size-report image: 512 KB flash at
 * 0x00080000, 96 KB SRAM at 0x20070000 (SRAM0 64 KB + SRAM1 32 KB, contiguous). The linker
 * refuses an image that does not fit. Sizes in bytes. */
MEMORY
{
  FLASH (rx)  : ORIGIN = 0x00080000, LENGTH = 512K
  RAM   (rwx) : ORIGIN = 0x20070000, LENGTH = 96K
}
SECTIONS
{
  .text : { KEEP(*(.vectors)) *(.text*) *(.rodata*) } > FLASH
  .ARM.exidx : { *(.ARM.exidx*) } > FLASH
  __data_load = LOADADDR(.data);
  .data : { __data_start = .; *(.data*) . = ALIGN(4); __data_end = .; } > RAM AT > FLASH
  .bss (NOLOAD) : { __bss_start = .; *(.bss*) *(COMMON) . = ALIGN(4); __bss_end = .; } > RAM
  .stack (NOLOAD) : { . = ALIGN(8); . += 4096; __stack_top = .; } > RAM
}
