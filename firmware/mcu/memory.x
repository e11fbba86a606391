/* Memory map of the image.
 * FLASH 512 KiB at 0x0000_0000 and RAM 64 KiB at 0x2000_0000: fits QEMU's mps2-an386
 * (Cortex-M4F; its code memory is at 0x0, SRAM at 0x2000_0000) and an STM32G4 (G474: 512 KiB
 * flash, 128 KiB SRAM) once FLASH's ORIGIN is moved to 0x0800_0000. (256 KiB until the CRC's
 * 64 KiB pair table took the replay image, with its test vectors, past it.)
 * For a real board edit ORIGIN/LENGTH only (firmware/mcu/README.md, "Flashing a real board"). */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 512K
  RAM   : ORIGIN = 0x20000000, LENGTH = 64K
}
