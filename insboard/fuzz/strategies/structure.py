"""Structure-aware mutations with a valid CRC: the frame is decoded, changed and re-encoded, so
it passes the receiver's CRC check and tests what the receiver does with the content.

Field boundary values (type min/max, 0, the documented range's ends and just outside, see
:mod:`insboard.fuzz.ranges`), a wrong protocol version, an unknown message id, a payload longer
or shorter than the layout, sequence jumps and wraps, ``t_us`` going backwards or wrapping."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from insboard.fuzz.mutation import Mutation, register
from insboard.fuzz.ranges import boundary_values
from insboard.fuzz.stream import U32, Rec, field_offsets
from protocol_spec.messages import MAX_PAYLOAD_BYTES, MESSAGES_BY_ID, PROTOCOL_VERSION

S = "structure"
OPS = ("field", "version", "msg_id", "longer", "shorter", "seq_jump", "seq_wrap", "t_back", "t_wrap")
_UNKNOWN_IDS = [i for i in range(256) if i not in MESSAGES_BY_ID]


def generate(rng: np.random.Generator, recs: Sequence[Rec]) -> Mutation | None:
    op = OPS[int(rng.integers(len(OPS)))]
    i = int(rng.integers(len(recs)))
    if op == "field":
        with_fields = [k for k, r in enumerate(recs) if MESSAGES_BY_ID[r.msg_id].fixed_fields]
        if not with_fields:
            return None
        i = with_fields[int(rng.integers(len(with_fields)))]
        fields = MESSAGES_BY_ID[recs[i].msg_id].fixed_fields
        f = fields[int(rng.integers(len(fields)))]
        vals = boundary_values(recs[i].msg_id, f) if f.type != "f32" else [0]
        return Mutation(S, op, i, (f.name, int(vals[int(rng.integers(len(vals)))])))
    if op == "version":
        v = [0, PROTOCOL_VERSION + 1, 0xFF][int(rng.integers(3))]
        return Mutation(S, op, i, (v,))
    if op == "msg_id":
        return Mutation(S, op, i, (_UNKNOWN_IDS[int(rng.integers(len(_UNKNOWN_IDS)))],))
    if op == "longer":
        return Mutation(S, op, i, (rng.bytes(int(rng.integers(1, 40))),))
    if op == "shorter":
        return Mutation(S, op, i, (int(rng.integers(1, 12)),))
    if op == "seq_jump":
        return Mutation(S, op, i, (int(rng.choice([2, 3, 10, 1000, 32767, 32768, 65535])),))
    if op == "t_back":
        return Mutation(S, op, i, (int(rng.choice([1, 1000, 10_000, 1_000_000])),))
    return Mutation(S, op, i)


@register(S, "field", "rec")
def _field(recs: list[Rec], m: Mutation) -> None:
    name, value = m.args
    r = recs[m.frame]
    where = field_offsets(r.msg_id).get(name) if r.msg_id in MESSAGES_BY_ID else None
    if where is None or where[0] + where[1].size > len(r.payload):
        return                                  # an earlier mutation changed the frame's layout
    off, st = where
    p = bytearray(r.payload)
    st.pack_into(p, off, value)
    recs[m.frame] = r._replace(payload=bytes(p))


@register(S, "version", "rec")
def _version(recs: list[Rec], m: Mutation) -> None:
    recs[m.frame] = recs[m.frame]._replace(version=m.args[0])


@register(S, "msg_id", "rec")
def _msg_id(recs: list[Rec], m: Mutation) -> None:
    recs[m.frame] = recs[m.frame]._replace(msg_id=m.args[0])


@register(S, "longer", "rec")
def _longer(recs: list[Rec], m: Mutation) -> None:
    r = recs[m.frame]
    room = MAX_PAYLOAD_BYTES - len(r.payload)
    recs[m.frame] = r._replace(payload=r.payload + bytes(m.args[0])[:max(0, room)])


@register(S, "shorter", "rec")
def _shorter(recs: list[Rec], m: Mutation) -> None:
    r = recs[m.frame]
    recs[m.frame] = r._replace(payload=r.payload[:max(0, len(r.payload) - m.args[0])])


@register(S, "seq_jump", "rec")
def _seq_jump(recs: list[Rec], m: Mutation) -> None:
    """This frame and the rest of the case: seq += k (k frames reported missing, or a jump back)."""
    for k in range(m.frame, len(recs)):
        recs[k] = recs[k]._replace(seq=(recs[k].seq + m.args[0]) & 0xFFFF)


@register(S, "seq_wrap", "rec")
def _seq_wrap(recs: list[Rec], m: Mutation) -> None:
    """Renumber from this frame on so the counter wraps 65535 -> 0 two frames later."""
    for n, k in enumerate(range(m.frame, len(recs))):
        recs[k] = recs[k]._replace(seq=(0xFFFE + n) & 0xFFFF)


@register(S, "t_back", "rec")
def _t_back(recs: list[Rec], m: Mutation) -> None:
    r = recs[m.frame]
    recs[m.frame] = r._replace(t_us=(r.t_us - m.args[0]) % U32)


@register(S, "t_wrap", "rec")
def _t_wrap(recs: list[Rec], m: Mutation) -> None:
    """Shift the clock from this frame on so it wraps past 2^32 us a few ms later."""
    shift = (U32 - 5000 - recs[m.frame].t_us) % U32
    for k in range(m.frame, len(recs)):
        recs[k] = recs[k]._replace(t_us=(recs[k].t_us + shift) % U32)
