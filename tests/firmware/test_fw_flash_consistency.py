"""The flash image is crash-consistent and the log survives resets, stray bytes and protection
(issue 13 item 3, second part): SIGKILL byte-exact, torn operations re-applied, an erase cut
short by a reset, write-protected blocks, a stray byte past the end."""

from __future__ import annotations

import os
import signal
import subprocess
import sys

import numpy as np
import pytest

from emulator.board import Board, BoardConfig
from emulator.parts.st_m25p64 import IMAGE_MAGIC, SECTOR_BYTES, SIZE_BYTES, St_M25P64
from firmware.app import FirmwareImage
from firmware.wire import OPCODE
from protocol_spec.codec import Decoder, Encoder, Frame
from protocol_spec.messages import ERROR_CODES, pack_args, unpack_result

MS = 1_000_000
_FRAMES = b"".join(Encoder().encode("gps_pps", {"pulse_count": k}, t_us=k) for k in range(4000))


class Rig:
    def __init__(self, flash_path) -> None:
        self.board = Board(BoardConfig(seed=2, flash_path=str(flash_path)))
        self.image = FirmwareImage()
        self.board.power_on(self.image)
        self.enc, self.dec, self.frames = Encoder(), Decoder(), []

    @property
    def flash(self) -> St_M25P64:
        return self.board.parts["flash"]

    def cmd(self, req: int, op: str, args: dict | None = None) -> None:
        self.board.uart1.send_from_host(self.enc.encode(
            "command", {"req_id": req, "opcode": OPCODE[op], "args": pack_args(op, args or {})}, t_us=0))

    def run_for(self, dt_ns: int) -> None:
        b = self.board
        b.sched.run_until(b.sched.now_ns + dt_ns)
        self.frames += [e for e in self.dec.feed(b.uart1.drain_tx(b.sched.now_ns)) if isinstance(e, Frame)]

    def answer(self, req: int) -> Frame:
        return [f for f in self.frames if f.name in ("ack", "nack") and f.fields["req_id"] == req][-1]


def _fill(path, n_bytes: int) -> None:
    """An image whose first ``n_bytes`` hold a log of valid frames."""
    part = St_M25P64(path)
    part.mem[:n_bytes] = np.frombuffer((_FRAMES * (n_bytes // len(_FRAMES) + 1))[:n_bytes], np.uint8)
    part.close()


def test_torn_erase_and_program_are_completed_when_the_image_is_opened(tmp_path):
    path = tmp_path / "flash.img"
    _fill(path, 2 * SECTOR_BYTES)
    raw = bytearray(path.read_bytes())
    assert raw[SIZE_BYTES:SIZE_BYTES + 8] == IMAGE_MAGIC
    # a kill between the journal entry and the erase itself: sector 1 not yet erased
    raw[SIZE_BYTES + 9] = 0xD8
    raw[SIZE_BYTES + 10:SIZE_BYTES + 14] = SECTOR_BYTES.to_bytes(4, "little")
    raw[SECTOR_BYTES:SECTOR_BYTES + 100] = b"\x55" * 100       # and half of it had gone already
    path.write_bytes(bytes(raw))
    part = St_M25P64(path)
    assert (part.mem[SECTOR_BYTES:2 * SECTOR_BYTES] == 0xFF).all()
    assert bytes(part.mem[:SECTOR_BYTES]) == (_FRAMES * 20)[:SECTOR_BYTES]
    part.close()
    assert path.read_bytes()[SIZE_BYTES + 9] == 0                 # journal cleared


def test_old_npz_image_is_converted(tmp_path):
    path = tmp_path / "flash.npz"
    blocks = np.array([3])
    with open(path, "wb") as f:
        np.savez(f, blocks=blocks, data=np.full((1, 4096), 0x12, np.uint8), status=np.int64(0x08))
    part = St_M25P64(path)
    assert part.mem[3 * 4096] == 0x12 and part.status_nv == 0x08
    assert os.path.getsize(path) == SIZE_BYTES + 512


_CHILD = r"""
import os, sys
from emulator.board import Board, BoardConfig
from firmware import flashlog
from firmware.app import FirmwareImage
from firmware.wire import OPCODE
from protocol_spec.codec import Encoder
from protocol_spec.messages import pack_args
path, witness, mode = sys.argv[1], sys.argv[2], sys.argv[3]
wfd = os.open(witness, os.O_WRONLY | os.O_CREAT | os.O_TRUNC)
orig = flashlog.FlashLog.append
def append(self, frame):             # the witness: every frame the firmware accepted for the log
    n = self.frames_logged
    orig(self, frame)
    if self.frames_logged != n:
        os.write(wfd, frame)
flashlog.FlashLog.append = append
b = Board(BoardConfig(seed=1, flash_path=path)); im = FirmwareImage(); b.power_on(im)
enc = Encoder()
def cmd(req, op):
    b.uart1.send_from_host(enc.encode("command", {"req_id": req, "opcode": OPCODE[op], "args": pack_args(op, {})}, t_us=0))
t = 200_000_000
b.sched.run_until(t)
cmd(1, "log_start")
erased = False
while True:
    t += 10_000_000
    b.sched.run_until(t)
    b.uart1.drain_tx(t)
    log = im.app.log
    if mode == "erase" and not erased and log.committed > 2 * 65536 + 1000:
        cmd(2, "log_stop"); b.sched.run_until(t + 50_000_000); cmd(3, "log_erase"); erased = True
        print("erase", log.committed, flush=True)
        continue
    if erased:
        print("erasing", len(log.erase_list), int(log.erasing), flush=True)
    else:
        print("committed", log.committed, flush=True)
"""


def _run_child(tmp_path, mode: str, stop) -> tuple[list[list[str]], bytes]:
    path, witness = tmp_path / "flash.img", tmp_path / "witness.bin"
    env = dict(os.environ, PYTHONHASHSEED="0")
    proc = subprocess.Popen([sys.executable, "-c", _CHILD, str(path), str(witness), mode],
                            stdout=subprocess.PIPE, text=True, env=env)
    lines: list[list[str]] = []
    try:
        for line in proc.stdout:
            lines.append(line.split())
            if stop(lines[-1]):
                break
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.kill()
        proc.wait(10)
    assert proc.returncode == -signal.SIGKILL
    return lines, witness.read_bytes()


@pytest.mark.slow
def test_sigkill_keeps_every_programmed_log_byte(tmp_path):
    lines, witness = _run_child(tmp_path, "log", lambda w: int(w[1]) > SECTOR_BYTES + 20_000)
    acked = int(lines[-1][1])                     # the firmware had programmed this much
    image = (tmp_path / "flash.img").read_bytes()[:SIZE_BYTES]
    assert acked > SECTOR_BYTES and image[:acked] == witness[:acked]          # byte-exact
    tail = image[acked:len(witness)]              # programmed after the last report: witness or blank
    assert all(a == b or a == 0xFF for a, b in zip(tail, witness[acked:]))
    assert image[len(witness):].count(0xFF) == SIZE_BYTES - len(witness)
    rig = Rig(tmp_path / "flash.img")             # and the next boot finds the end again
    rig.run_for(300 * MS)
    assert rig.image.app.log.committed >= acked
    dec = Decoder()
    logged = [e for e in dec.feed(image[:rig.image.app.log.committed]) if isinstance(e, Frame)]
    assert dec.counters.crc_errors == 0 and len(logged) > 1000


@pytest.mark.slow
def test_sigkill_during_log_erase_never_brings_stale_frames_back(tmp_path):
    lines, _ = _run_child(tmp_path, "erase", lambda w: w[0] == "erasing" and w[1] == "1")
    rig = Rig(tmp_path / "flash.img")
    rig.run_for(300 * MS)
    log = rig.image.app.log
    assert log.committed == 0 and log.erasing       # stale sector(s) found, being erased
    rig.cmd(1, "log_info")
    rig.cmd(2, "log_start")
    rig.run_for(100 * MS)
    assert unpack_result("log_info", rig.answer(1).fields["result"])["used_bytes"] == 0
    assert rig.answer(2).name == "nack" and rig.answer(2).fields["error"] == ERROR_CODES["busy"]
    rig.run_for(3500 * MS)
    assert not log.erasing and (rig.flash.mem[:3 * SECTOR_BYTES] == 0xFF).all()
    rig.cmd(3, "log_start")
    rig.run_for(100 * MS)
    assert rig.answer(3).name == "ack"


def test_reset_during_log_erase_does_not_disable_the_log(tmp_path):
    path = tmp_path / "flash.img"
    _fill(path, 3 * SECTOR_BYTES - 500)
    rig = Rig(path)
    rig.run_for(300 * MS)
    assert rig.image.app.log.committed == 3 * SECTOR_BYTES - 500
    rig.cmd(1, "log_erase")
    rig.run_for(1500 * MS)                 # sector 0 erased, sector 1's erase under way
    rig.cmd(2, "reset")
    rig.run_for(300 * MS)
    app = rig.image.app
    assert rig.image.boots == 2 and app.flash_wait     # RDID ignored while WIP: wait, not fail
    rig.cmd(3, "log_read", {"address": 0, "length": 100})
    rig.run_for(1000 * MS)
    assert rig.answer(3).fields["error"] == ERROR_CODES["busy"]
    assert app.flash_ok and app.log.committed == 0     # mounted once idle; sector 2 is stale
    rig.run_for(2500 * MS)
    assert not app.log.erasing and (rig.flash.mem[:3 * SECTOR_BYTES] == 0xFF).all()
    rig.cmd(4, "log_start")
    rig.run_for(100 * MS)
    assert rig.answer(4).name == "ack"


@pytest.mark.parametrize("bp,detail", [(7, 2), (1, None)])
def test_write_protected_blocks(tmp_path, bp, detail):
    path = tmp_path / "flash.img"
    part = St_M25P64(path)
    part.status_nv = bp << 2
    part.close()
    rig = Rig(path)
    rig.run_for(300 * MS)
    rig.cmd(1, "log_start")
    rig.cmd(2, "log_info")
    rig.run_for(100 * MS)
    cap = unpack_result("log_info", rig.answer(2).fields["result"])["capacity_bytes"]
    if detail is not None:                  # all protected: refused, not silently 0xFF
        assert rig.answer(1).name == "nack" and rig.answer(1).fields["detail"] == detail
        assert cap == 0
    else:                                   # top 1/64 protected: the log stops below it
        assert rig.answer(1).name == "ack" and cap == SIZE_BYTES - SIZE_BYTES // 64


@pytest.mark.parametrize("where", ["in_page", "sector_head"])
def test_a_stray_byte_past_the_end_does_not_move_it(tmp_path, where):
    path = tmp_path / "flash.img"
    used = SECTOR_BYTES + 1234
    _fill(path, used)
    part = St_M25P64(path)
    at = SIZE_BYTES // 2 + (777 if where == "in_page" else 0)
    part.mem[at] = 0x42
    part.close()
    rig = Rig(path)
    rig.run_for(300 * MS)
    log = rig.image.app.log
    assert log.committed == used
    assert log.stale_sectors == (0 if where == "in_page" else 1)   # a stray sector head: erased
