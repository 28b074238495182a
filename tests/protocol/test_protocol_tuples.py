"""Decoder(tuples_for=...): the hot messages as plain tuples. Same checks, counters, sequence
gaps and chunking invariance as the all-Frame decoder; frame_of_tuple gives the Frame back."""

from __future__ import annotations

import pytest
from hypothesis import given, strategies as st

from protocol_spec.codec import (Decoder, Encoder, Frame, frame_from_content, frame_of_tuple)
from protocol_spec.messages import HEADER_BYTES, MESSAGES_BY_ID, MESSAGES_BY_NAME

FIXED_IDS = frozenset(m.id for m in MESSAGES_BY_ID.values() if m.bytes_field is None)
NAMES = sorted(MESSAGES_BY_NAME)


def _fields(name: str, data) -> dict:
    m = MESSAGES_BY_NAME[name]
    return {f.name: data.draw(st.binary(max_size=m.max_bytes)) if f.is_bytes
            else data.draw(st.integers(int(f.min_value), int(f.max_value))) for f in m.fields}


def _stream(data) -> bytes:
    enc = Encoder(seq=data.draw(st.integers(0, 0xFFFF)))
    out = b""
    for i in range(data.draw(st.integers(1, 8))):
        name = data.draw(st.sampled_from(NAMES))
        if data.draw(st.integers(0, 5)) == 0:
            enc.seq = data.draw(st.integers(0, 0xFFFF))          # a sequence gap
        out += enc.encode(name, _fields(name, data), i * 1000)
    return out


def _mutate(stream: bytes, data) -> bytes:
    buf = bytearray(stream)
    for _ in range(data.draw(st.integers(0, 4))):
        if not buf:
            break
        pos = data.draw(st.integers(0, len(buf) - 1))
        kind = data.draw(st.sampled_from(["set", "insert", "delete"]))
        if kind == "set":
            buf[pos] = data.draw(st.integers(0, 255))
        elif kind == "insert":
            buf[pos:pos] = data.draw(st.binary(min_size=1, max_size=300))
        else:
            del buf[pos:pos + data.draw(st.integers(1, 40))]
    return bytes(buf)


def _feed(dec: Decoder, stream: bytes, cuts: list[int]) -> list:
    events, prev = [], 0
    for c in sorted({c % (len(stream) + 1) for c in cuts}) + [len(stream)]:
        events += dec.feed(stream[prev:c])
        prev = c
    return events + dec.flush()


def _as_frames(events: list) -> list:
    return [frame_of_tuple(e) if type(e) is tuple else e for e in events]


@given(data=st.data(), cuts=st.lists(st.integers(0, 5000), max_size=10))
def test_tuples_are_the_frames_with_the_same_counters(data, cuts):
    stream = _mutate(_stream(data), data)
    ref_dec, tup_dec = Decoder(), Decoder(tuples_for=FIXED_IDS)
    ref = _feed(ref_dec, stream, [])
    got = _feed(tup_dec, stream, cuts)
    assert _as_frames(got) == ref
    assert tup_dec.counters == ref_dec.counters
    for ev in got:
        if type(ev) is tuple:
            assert ev[1] in FIXED_IDS and len(ev) == 4 + len(MESSAGES_BY_ID[ev[1]].names)
        else:
            assert not (isinstance(ev, Frame) and ev.msg_id in FIXED_IDS and ev.extra_bytes == 0)


def test_extra_payload_bytes_stay_a_frame():
    m = MESSAGES_BY_NAME["imu_raw"]
    body = m.frame_struct.pack(1, m.id, 5, 1000, *range(len(m.names))) + b"\x07\x08"
    wire = frame_from_content(body)
    plain = Encoder(seq=6).encode("imu_raw", dict(zip(m.names, range(len(m.names)))), 2000)
    ev, ev2 = Decoder(tuples_for={m.id}).feed(wire + plain)
    assert isinstance(ev, Frame) and ev.extra_bytes == 2
    assert ev2 == (1, m.id, 6, 2000, *range(len(m.names)))
    assert frame_of_tuple(ev2) == Decoder().feed(plain)[0]
    assert len(body) == HEADER_BYTES + m.fixed_size + 2


@pytest.mark.parametrize("bad", [MESSAGES_BY_NAME["gps_bytes"].id, 250, "imu_raw"])
def test_tuples_only_for_fixed_layout_messages(bad):
    with pytest.raises(ValueError):
        Decoder(tuples_for=[bad])
