"""Flash logging on the M25P64: telemetry frames appended as a byte stream of whole encoded frames.

Layout: the log is one contiguous byte stream from address 0; its content is complete wire frames
(0x00, COBS(...), 0x00), so a download is verified by decoding it (every frame carries its CRC).

Writing never blocks acquisition: :meth:`append` copies a frame into a RAM queue (capped at
``RAM_QUEUE_BYTES``; a frame that does not fit whole is not logged and is counted in
``frames_not_logged``); :meth:`service`, called from the 100 Hz housekeeping timer, polls WIP
(RDSR) and, when the flash is idle, starts the next page program (WREN + PP of up to 256 bytes,
never crossing a page; ~1.4 ms typ). At ≤ 1 page per 10 ms tick the log takes up to 25.6 kB/s,
about four times the default telemetry rate.

Erasing (documented choice: erase-on-demand plus erase-on-command): the invariant is "everything
past the log's end is erased". ``log_erase`` erases the used sectors (64 KiB each, ~1 s typ
apiece) in the background, sector by sector. When the write pointer enters a new sector, its
first page is read; if it is not blank (a flash that was never erased), that sector is erased
first (on demand). Frames arriving while an erase runs wait in the RAM queue; those that do not
fit are counted.

Finding the end at boot (:meth:`mount`): binary search for the first erased page (256 × 0xFF),
then the used length of the page before it is the position after its last non-0xFF byte.
"""

from __future__ import annotations

from firmware.drivers.m25p64 import CAPACITY_BYTES, PAGE_BYTES, SECTOR_BYTES, M25p64

RAM_QUEUE_BYTES = 8192
_BLANK_PAGE = b"\xff" * PAGE_BYTES


class FlashLog:
    """The log's state machine: idle / logging / erasing, with a RAM queue in front of the flash."""

    def __init__(self, flash: M25p64, capacity_bytes: int = CAPACITY_BYTES) -> None:
        self.flash = flash
        self.capacity = capacity_bytes
        self.committed = 0            # bytes programmed (readable)
        self.queue = bytearray()      # accepted, not yet programmed
        self.logging = False
        self.erase_next = -1          # next sector address to erase, -1 when not erasing
        self.erase_end = 0
        self.busy = False             # a program/erase was started and WIP not yet seen clear
        self.erase_last_busy = False  # the last sector erase of a log_erase is still running
        self.blank_checked = 0        # sector start addresses known blank up to here (exclusive)
        self.frames_logged = 0
        self.frames_not_logged = 0
        self.errors = 0
        self.full = False

    # -- boot ------------------------------------------------------------------------------
    def _page_blank(self, page: int) -> bool:
        return self.flash.read(page * PAGE_BYTES, PAGE_BYTES) == _BLANK_PAGE

    def mount(self) -> int:
        """Find the log's end (binary search for the first erased page); returns used bytes."""
        pages = self.capacity // PAGE_BYTES
        lo, hi = 0, pages           # invariant: pages < lo are used, pages >= hi are blank
        while lo < hi:
            mid = (lo + hi) // 2
            if self._page_blank(mid):
                hi = mid
            else:
                lo = mid + 1
        if lo == 0:
            self.committed = 0
        else:
            last = self.flash.read((lo - 1) * PAGE_BYTES, PAGE_BYTES)
            self.committed = (lo - 1) * PAGE_BYTES + len(last.rstrip(b"\xff"))
        self.blank_checked = (self.committed // SECTOR_BYTES + 1) * SECTOR_BYTES
        self.full = self.committed >= self.capacity
        return self.committed

    # -- state -----------------------------------------------------------------------------
    @property
    def used_bytes(self) -> int:
        return self.committed + len(self.queue)

    @property
    def erasing(self) -> bool:
        """A ``log_erase`` is under way, until its last sector erase has finished (WIP clear)."""
        return self.erase_next >= 0 or self.erase_last_busy

    def start(self) -> None:
        self.logging = True

    def stop(self) -> None:
        """Stop accepting frames; what is queued is still programmed by :meth:`service`."""
        self.logging = False

    def erase(self) -> None:
        """Erase the used sectors in the background (callers check ``logging`` first)."""
        used = self.used_bytes
        self.queue.clear()
        self.committed = 0
        self.full = False
        if used:
            self.erase_next = 0
            self.erase_end = ((used + SECTOR_BYTES - 1) // SECTOR_BYTES) * SECTOR_BYTES
        self.blank_checked = self.erase_end if used else self.blank_checked

    # -- data path -------------------------------------------------------------------------
    def append(self, frame: bytes) -> None:
        if not self.logging:
            return
        if len(self.queue) + len(frame) > RAM_QUEUE_BYTES or self.used_bytes + len(frame) > self.capacity:
            self.frames_not_logged += 1
            if self.used_bytes + len(frame) > self.capacity:
                self.full = True
            return
        self.queue += frame
        self.frames_logged += 1

    def service(self) -> None:
        """One non-blocking step: poll WIP; start one erase or one page program when idle."""
        flash = self.flash
        if self.busy:
            if flash.busy():
                return
            self.busy = False
            self.erase_last_busy = False
        if self.erase_next >= 0:
            if not flash.start_sector_erase(self.erase_next):
                self.errors += 1
                self.erase_next = -1
                return
            self.busy = True
            self.erase_next += SECTOR_BYTES
            if self.erase_next >= self.erase_end:
                self.erase_next = -1
                self.erase_last_busy = True
            return
        if not self.queue:
            return
        address = self.committed
        room = PAGE_BYTES - address % PAGE_BYTES
        if len(self.queue) < room and self.logging:
            return                    # wait for a full page while logging; flush once stopped
        if address % SECTOR_BYTES == 0 and address >= self.blank_checked:
            self.blank_checked = address + SECTOR_BYTES
            if not self._page_blank(address // PAGE_BYTES):
                if flash.start_sector_erase(address):
                    self.busy = True
                else:
                    self.errors += 1
                return
        n = min(room, len(self.queue))
        if not flash.start_program(address, bytes(self.queue[:n])):
            self.errors += 1
            return
        del self.queue[:n]
        self.committed += n
        self.busy = True

    def read(self, address: int, length: int) -> bytes:
        return self.flash.read(address, length)
