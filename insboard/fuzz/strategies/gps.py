"""GPS payload mutations inside ``gps_bytes`` frames, re-encoded with a valid CRC: a broken NMEA
checksum, an over-long NMEA sentence, a UBX message whose length field lies."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from insboard.fuzz.mutation import Mutation, register
from insboard.fuzz.stream import Rec
from protocol_spec.messages import MESSAGES_BY_NAME

S = "gps"
OPS = ("nmea_checksum", "nmea_overlong", "ubx_length")
_GPS = MESSAGES_BY_NAME["gps_bytes"]
_MAX = _GPS.max_bytes
_UBX_SYNC = b"\xb5\x62"


def _has(op: str, data: bytes) -> bool:
    if op == "ubx_length":
        k = data.find(_UBX_SYNC)
        return k >= 0 and k + 6 <= len(data)
    k = data.find(b"*")
    return k >= 0 and k + 3 <= len(data)


def generate(rng: np.random.Generator, recs: Sequence[Rec]) -> Mutation | None:
    op = OPS[int(rng.integers(len(OPS)))]
    cands = [k for k, r in enumerate(recs) if r.msg_id == _GPS.id and _has(op, r.payload)]
    if not cands:
        return None
    i = cands[int(rng.integers(len(cands)))]
    if op == "nmea_checksum":
        return Mutation(S, op, i, (int(rng.integers(1, 256)),))          # xor into the checksum
    if op == "nmea_overlong":
        return Mutation(S, op, i, (int(rng.integers(40, 200)),))         # extra characters
    return Mutation(S, op, i, (int(rng.choice([0, 1, 0xFF, 0x7FFF, 0xFFFF])),))


@register(S, "nmea_checksum", "rec")
def _checksum(recs: list[Rec], m: Mutation) -> None:
    r = recs[m.frame]
    d = r.payload
    k = d.find(b"*")
    if k < 0 or k + 3 > len(d):
        return
    try:
        old = int(d[k + 1:k + 3], 16)
    except ValueError:
        old = 0
    new = f"{(old ^ m.args[0]) & 0xFF:02X}".encode()
    recs[m.frame] = r._replace(payload=d[:k + 1] + new + d[k + 3:])


@register(S, "nmea_overlong", "rec")
def _overlong(recs: list[Rec], m: Mutation) -> None:
    r = recs[m.frame]
    d = r.payload
    k = d.find(b"*")
    if k < 0:
        return
    fill = (b",9" * m.args[0])[:m.args[0]]
    data = (d[:k] + fill + d[k:])[:_MAX]
    recs[m.frame] = r._replace(payload=data)


@register(S, "ubx_length", "rec")
def _ubx_length(recs: list[Rec], m: Mutation) -> None:
    r = recs[m.frame]
    d = bytearray(r.payload)
    k = d.find(_UBX_SYNC)
    if k < 0 or k + 6 > len(d):
        return
    d[k + 4:k + 6] = int(m.args[0]).to_bytes(2, "little")
    recs[m.frame] = r._replace(payload=bytes(d))
