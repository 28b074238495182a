"""M25P64 64-Mbit serial flash (ST/Numonyx) on SPI1 with its own chip-select cs1.

Datasheet facts used (M25P64 Rev. 8, §6 instructions, §9 AC/timing):

* SPI mode 0 or 3, 8-bit; up to 50 MHz (the dsPIC runs SPI1 at ≤ 10 MHz).
* RDID 0x9F → manufacturer 0x20, memory type 0x20, capacity 0x17 (64 Mbit).
* WREN 0x06 (sets WEL; required before PP/SE/BE/WRSR, which clear it), RDSR 0x05 (bit 0 WIP,
  bit 1 WEL), READ 0x03 + 24-bit address, PP 0x02 + address + 1..256 bytes within one 256-byte page
  (the address wraps inside the page; programming only clears bits), SE 0xD8 + address (64 KiB
  sector), BE 0xC7.
* Busy times: PP 1.4 ms typ / 5 ms max, SE 1 s typ / 3 s max, BE 68 s typ. The driver never
  waits for them: callers poll :meth:`busy` from a timer.
"""

from __future__ import annotations

from firmware.chipselect import PinSelect

RDID, WREN, RDSR, READ, PP, SE = 0x9F, 0x06, 0x05, 0x03, 0x02, 0xD8
JEDEC_ID = b"\x20\x20\x17"
PAGE_BYTES = 256
SECTOR_BYTES = 64 * 1024
CAPACITY_BYTES = 8 * 1024 * 1024
SR_WIP, SR_WEL = 0x01, 0x02
SR_BP_SHIFT, SR_BP_MASK = 2, 0x07


def protected_from(status: int) -> int:
    """Lowest write-protected address for status register ``status`` (BP2..BP0 protect the top
    1/64 .. all of the chip; 0: nothing, i.e. CAPACITY_BYTES)."""
    bp = (status >> SR_BP_SHIFT) & SR_BP_MASK
    return CAPACITY_BYTES if bp == 0 else 0 if bp == 7 else CAPACITY_BYTES - (CAPACITY_BYTES >> (7 - bp))
MODE = (8_000_000, 0, 0, 8)  # reaches 7.37 MHz on the dsPIC prescalers; 10 MHz gave MISO timing faults


class M25p64:
    """Flash driver: non-blocking program/erase (start, then poll ``busy``), blocking reads."""

    __slots__ = ("cs", "faults")

    def __init__(self, cs: PinSelect) -> None:
        self.cs = cs
        self.faults = 0

    def read_id(self) -> bytes:
        rx = bytearray(4)
        with self.cs as spi:
            spi.write_readinto(bytes([RDID, 0, 0, 0]), rx)
        return bytes(rx[1:])

    def status(self) -> int:
        rx = bytearray(2)
        with self.cs as spi:
            spi.write_readinto(bytes([RDSR, 0]), rx)
        return rx[1]

    def busy(self) -> bool:
        return bool(self.status() & SR_WIP)

    def read(self, address: int, length: int) -> bytes:
        buf = bytearray(4 + length)
        out = bytes([READ, address >> 16 & 0xFF, address >> 8 & 0xFF, address & 0xFF]) + bytes(length)
        with self.cs as spi:
            spi.write_readinto(out, buf)
        return bytes(buf[4:])

    def _write_enable(self) -> bool:
        with self.cs as spi:
            spi.write(bytes([WREN]))
        if not self.status() & SR_WEL:
            self.faults += 1
            return False
        return True

    def start_program(self, address: int, data: bytes) -> bool:
        """WREN + PP of ``data`` (must not cross a page boundary); returns False if WEL did not set."""
        if not data or (address % PAGE_BYTES) + len(data) > PAGE_BYTES:
            raise ValueError("page program must stay inside one 256-byte page")
        if not self._write_enable():
            return False
        with self.cs as spi:
            spi.write(bytes([PP, address >> 16 & 0xFF, address >> 8 & 0xFF, address & 0xFF]) + data)
        return True

    def start_sector_erase(self, address: int) -> bool:
        if not self._write_enable():
            return False
        with self.cs as spi:
            spi.write(bytes([SE, address >> 16 & 0xFF, address >> 8 & 0xFF, address & 0xFF]))
        return True
