"""``insboard decode FILE|-``: a raw link byte stream to JSON lines.

One object per decoded frame ``{"message", "seq", "t_us", "fields"}`` (bytes as hex; command and
ack frames also get their args/result decoded under ``"args"``/``"result"``), one per
corruption ``{"event": reason, "nbytes", "detail", ...}`` and per gap
``{"event": "sequence_gap", "expected", "got", "missing"}``, then ``{"summary": {counters}}``.
Exit 0 on any input; 2 only when the file cannot be read.
"""

from __future__ import annotations

import argparse
import json
import os
import select
import sys
from typing import Any, BinaryIO

from protocol_spec.codec import Corruption, Decoder, Event, Frame, SequenceGap
from protocol_spec.messages import MESSAGES_BY_NAME, to_si, unpack_args, unpack_result

HELP = "decode a raw link byte stream (file or -) to JSON lines"
CHUNK_BYTES = 64 * 1024


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", metavar="FILE|-", help="raw bytes as received from the board ('-' = stdin)")
    parser.add_argument("--si", action="store_true", help="also print physical values (raw*scale+offset) as \"si\"")
    parser.add_argument("--only", metavar="NAME[,NAME]", default=None,
                        help="print only these messages (events and the summary are always printed)")
    parser.add_argument("--no-events", action="store_true", help="do not print corruption/gap events")


def _jsonable(v: Any) -> Any:
    return v.hex() if isinstance(v, (bytes, bytearray)) else v


def frame_json(ev: Frame, si: bool = False) -> dict[str, Any]:
    out: dict[str, Any] = {"message": ev.name, "seq": ev.seq, "t_us": ev.t_us,
                           "fields": {k: _jsonable(v) for k, v in ev.fields.items()}}
    if ev.extra_bytes:
        out["extra_bytes"] = ev.extra_bytes
    if ev.name == "command":
        out["args"] = unpack_args(ev.fields["opcode"], ev.fields["args"])
    elif ev.name == "ack":
        out["result"] = unpack_result(ev.fields["opcode"], ev.fields["result"])
    if si:
        out["si"] = {k: _jsonable(v) for k, v in to_si(ev.name, ev.fields).items()}
    return out


def event_json(ev: Event, si: bool = False) -> dict[str, Any]:
    if isinstance(ev, Frame):
        return frame_json(ev, si)
    if isinstance(ev, SequenceGap):
        return {"event": "sequence_gap", "expected": ev.expected, "got": ev.got, "missing": ev.missing}
    assert isinstance(ev, Corruption)
    out: dict[str, Any] = {"event": ev.reason, "nbytes": ev.nbytes, "detail": ev.detail}
    for k in ("msg_id", "version", "seq", "t_us"):
        v = getattr(ev, k)
        if v is not None:
            out[k] = v
    if ev.payload:
        out["payload"] = ev.payload.hex()
    return out


def _open(path: str) -> BinaryIO:
    if path == "-":
        return sys.stdin.buffer
    return open(path, "rb")  # noqa: SIM115


def run(args: argparse.Namespace) -> int:
    only = None
    if args.only:
        only = {n.strip() for n in args.only.split(",") if n.strip()}
        unknown = sorted(only - set(MESSAGES_BY_NAME))
        if unknown:
            print(f"insboard decode: error: unknown message(s) {', '.join(unknown)}", file=sys.stderr)
            return 2
    try:
        fh = _open(args.file)
    except OSError as exc:
        print(f"insboard decode: error: cannot read {args.file}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    dec = Decoder()
    out = sys.stdout
    dumps = json.dumps

    def emit(events: list[Event]) -> None:
        lines = []
        for ev in events:
            if isinstance(ev, Frame):
                if only is not None and ev.name not in only:
                    continue
            elif args.no_events:
                continue
            lines.append(dumps(event_json(ev, args.si), separators=(",", ":")))
        if lines:
            out.write("\n".join(lines) + "\n")

    from insboard.stopping import stop_on_signals

    try:
        with fh if fh is not sys.stdin.buffer else _nullctx(fh), stop_on_signals() as stop:
            for chunk in _chunks(fh, args.file == "-", lambda: bool(stop)):
                if chunk is None:
                    return 2
                emit(dec.feed(chunk))
        emit(dec.flush())
        out.write(dumps({"summary": dec.counters.as_dict()}) + "\n")
        out.flush()
    except BrokenPipeError:
        return 0
    if stop:
        print(f"insboard decode: stopped by signal {stop.signum}", file=sys.stderr)
    return stop.exit_status


def _chunks(fh: BinaryIO, stream: bool, stop: Any) -> Any:
    """The input in chunks until EOF or ``stop()``; a stream (stdin: a pipe or terminal) as
    bytes arrive, polled every 0.1 s so a signal ends it at once; None after a read error."""
    while not stop():
        try:
            if stream:
                fd = fh.fileno()
                if not select.select([fd], [], [], 0.1)[0]:
                    continue
                chunk = os.read(fd, CHUNK_BYTES)
            else:
                chunk = fh.read(CHUNK_BYTES)
        except OSError as exc:  # e.g. a directory
            print(f"insboard decode: error: cannot read {getattr(fh, 'name', '-')}: "
                  f"{exc.strerror or exc}", file=sys.stderr)
            yield None
            return
        if not chunk:
            return
        yield chunk


class _nullctx:
    def __init__(self, obj: Any) -> None:
        self.obj = obj

    def __enter__(self) -> Any:
        return self.obj

    def __exit__(self, *exc: Any) -> None:
        return None
