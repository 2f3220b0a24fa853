/* QEMU mps2-an386 (Cortex-M4F), as `info mtree` shows it in QEMU 7.2:
   ZBT SSRAM1 at 0x0000_0000 (4 MiB, holds code: the "flash"),
   ZBT SSRAM2/3 at 0x2000_0000 (4 MiB, data and stack). */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 4M
  RAM   : ORIGIN = 0x20000000, LENGTH = 4M
}
