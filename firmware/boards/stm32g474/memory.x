/* STM32G474RE (NUCLEO-G474RE): 512 KiB flash at 0x0800_0000, 128 KiB SRAM at 0x2000_0000
 * (SRAM1 80 KiB + SRAM2 16 KiB + CCM SRAM 32 KiB aliased contiguously at 0x2000_0000 on the
 * G474: RM0440 §2.4; the image uses only the first 96 KiB block's worth in practice). */
MEMORY
{
  FLASH : ORIGIN = 0x08000000, LENGTH = 512K
  RAM   : ORIGIN = 0x20000000, LENGTH = 128K
}
