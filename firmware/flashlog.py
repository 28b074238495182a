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
apiece) in the background, sector 0 first, so an erase cut short by a reset leaves a log that
reads as empty; ``erasing`` stays true until the last sector erase has finished. When the write
pointer enters a new sector, its first page is read; if it is not blank (a flash that was never
erased), that sector is erased first (on demand). Frames arriving while an erase runs wait in
the RAM queue; those that do not fit are counted.

Finding the end at boot (:meth:`mount`): the log is the run of sectors from 0 whose first page
is not blank; the end is found by binary search for the first erased page (256 × 0xFF) inside
the run's last sector (a sector counts as used when its first 16 bytes are not all 0xFF, or
its first page is not blank: 128 short reads at boot), then the used length of the page before it is the position after its
last non-0xFF byte. Non-blank sectors past the run (an erase cut short by a reset, stray data)
break the invariant: they are erased in the background (``erasing``), so they never read back
as log and the log works again within seconds. A stray byte outside a sector's first 16 bytes
does not move the end. Block protection (status BP2..BP0) limits the log to the unprotected bottom
of the chip (``capacity``); with no room left ``log_start`` is refused.
"""

from __future__ import annotations

from firmware.drivers.m25p64 import CAPACITY_BYTES, PAGE_BYTES, SECTOR_BYTES, M25p64, protected_from

RAM_QUEUE_BYTES = 8192
#: a log sector holds data from its first byte on (the log is one byte stream): its first 16
#: bytes tell a used sector; a head of 0xFF (rare: saturated counters, all-ones samples) is
#: confirmed with the whole first page before the log is taken to end there
SECTOR_HEAD_BYTES = 16
_BLANK_PAGE = b"\xff" * PAGE_BYTES


class FlashLog:
    """The log's state machine: idle / logging / erasing, with a RAM queue in front of the flash."""

    def __init__(self, flash: M25p64, capacity_bytes: int = CAPACITY_BYTES) -> None:
        self.flash = flash
        self.capacity = capacity_bytes
        self.chip_bytes = capacity_bytes
        self.committed = 0            # bytes programmed (readable)
        self.queue = bytearray()      # accepted, not yet programmed
        self.logging = False
        self.erase_list: list[int] = []   # sector addresses still to erase (background)
        self.busy = False             # a program/erase was started and WIP not yet seen clear
        self.erase_last_busy = False  # the last sector erase of a log_erase is still running
        self.blank_checked = 0        # sector start addresses known blank up to here (exclusive)
        self.frames_logged = 0
        self.frames_not_logged = 0
        self.errors = 0
        self.full = False
        self.stale_sectors = 0        # non-blank sectors past the log found at mount

    # -- boot ------------------------------------------------------------------------------
    def _page_blank(self, page: int) -> bool:
        return self.flash.read(page * PAGE_BYTES, PAGE_BYTES) == _BLANK_PAGE

    def mount(self) -> int:
        """Find the log's end and schedule the erase of stale sectors; returns used bytes."""
        self.capacity = min(self.chip_bytes, protected_from(self.flash.status()))
        per_sector = SECTOR_BYTES // PAGE_BYTES
        sectors = self.capacity // SECTOR_BYTES
        head = b"\xff" * SECTOR_HEAD_BYTES
        used = [self.flash.read(k * SECTOR_BYTES, SECTOR_HEAD_BYTES) != head for k in range(sectors)]
        run = 0
        while run < sectors and (used[run] or not self._page_blank(run * per_sector)):
            used[run] = True              # a head of 0xFF inside frame data: the page decides
            run += 1
        lo, hi = max(0, run - 1) * per_sector, run * per_sector   # the end is in sector run-1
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
        self.erase_list = [k * SECTOR_BYTES for k in range(run + 1, sectors) if used[k]]
        self.stale_sectors = len(self.erase_list)
        return self.committed

    # -- state -----------------------------------------------------------------------------
    @property
    def used_bytes(self) -> int:
        return self.committed + len(self.queue)

    @property
    def erasing(self) -> bool:
        """A ``log_erase`` is under way, until its last sector erase has finished (WIP clear)."""
        return bool(self.erase_list) or self.erase_last_busy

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
        self.full = self.capacity == 0
        if used:
            end = ((used + SECTOR_BYTES - 1) // SECTOR_BYTES) * SECTOR_BYTES
            self.erase_list = sorted(set(self.erase_list) | set(range(0, end, SECTOR_BYTES)))
            self.blank_checked = end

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
        if self.erase_list:
            if not flash.start_sector_erase(self.erase_list.pop(0)):
                self.errors += 1
                self.erase_list.clear()
                return
            self.busy = True
            self.erase_last_busy = not self.erase_list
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
