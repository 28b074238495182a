"""Decoded frames → SI samples (host/samples.py) on the board's time base.

Physical values come from the spec's ``scale``/``offset`` (``raw * scale + offset``, spec.toml);
then the board calibration profile is applied per axis, thesis eq. 4.29:
``ω_in = scale · (ω_out − offset)`` (likewise the accelerometer), and the compass calibration
(hard iron ``h`` and soft-iron matrix ``M``): ``H_corr = M · (H − h)``.

Time: the header's ``t_us`` is a 32-bit microsecond counter (wraps after 71.6 min);
:class:`TimeUnwrapper` extends it to an unbounded count using the half-range rule, so frames that
arrive slightly out of time order across a wrap are placed correctly. A board reboot (a
``hello`` with seq 0 whose clock is behind) restarts the board clock; ingest then continues the
host time base 1 s after the last frame (counted in ``board_resets``), so ``t_s`` stays
monotonic for the estimators (after a reboot it is no longer the board's own clock).

Hot path: the pipeline's decoder hands ``imu_raw``, ``adc_raw`` and ``air_data`` frames over as
plain tuples ``(version, msg_id, seq, t_us, *fields)`` (codec ``Decoder(tuples_for=TUPLE_IDS)``)
to :meth:`Ingest.on_events`; a Frame of them (the live link reader, tests) is turned into the
same tuple, so both give the same samples.

A sink with ``on_imu_values(t_s, gyro_b_rps, accel_b_mps2)``, ``on_mag_values(t_s, field_b_apm)``
and ``on_pitot_values(t_s, diff_pressure_pa)`` methods beside its own ``on_imu``/``on_mag``/
``on_pitot`` (the Navigator) gets those samples through them, as floats and 3-tuples of floats,
instead of as a sample object each (the replay's hot path; the gyro temperatures are then not
passed); with its ``on_adc_values(t_s, field_b_apm, diff_pressure_pa)`` too, an ADC sample with
both readings valid comes in one call.

Health (host/health.py): every IMU sample passes :class:`~host.health.ImuHealth` (``ingest.health``)
before the sink: invalid or implausible axes are held at their last good value, the 5 V rail's
effect on the gyro zeros is compensated from the status frames, link gaps are bridged at the
nominal rate; magnetometer and pitot samples at the ADC's 0 or full scale are dropped (counted in
``clipped``: a clipped reading says only that the true value is beyond it).
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from operator import itemgetter
from pathlib import Path
from typing import Any, Callable, Iterable, Protocol

import numpy as np

from host.gps_ingest import GpsIngest
from host.health import ImuHealth
from host.json_file import read_json
from host.samples import (BaroSample, GpsFix, ImuSample, MagSample, PitotSample, Pseudoranges,
                          fast_constructor)
from protocol_spec.codec import Frame, frame_of_tuple
from protocol_spec.messages import MESSAGES_BY_NAME

WRAP_US = 1 << 32
HALF_WRAP_US = 1 << 31
RESET_GAP_US = 1_000_000        # host time inserted at a board reboot (hello with seq 0)
DEG2RAD = math.pi / 180.0

#: the tuple messages' fields in wire order (the handlers unpack them so; checked against the spec)
TUPLE_FIELDS: dict[str, tuple[str, ...]] = {
    "imu_raw": ("gyro_x_raw", "gyro_y_raw", "gyro_z_raw", "accel_x_raw", "accel_y_raw",
                "accel_z_raw", "gyro_x_temp_raw", "gyro_y_temp_raw", "gyro_z_temp_raw", "invalid"),
    "adc_raw": ("mag_x_adc", "mag_y_adc", "mag_z_adc", "diff_pressure_adc"),
    "air_data": ("pressure_raw", "pressure_temp_raw"),
}
for _name, _fields in TUPLE_FIELDS.items():
    if MESSAGES_BY_NAME[_name].names != _fields:  # pragma: no cover - spec changed
        raise ImportError(f"host.ingest: {_name} fields changed in the spec: update TUPLE_FIELDS")
#: message ids for ``Decoder(tuples_for=...)``
TUPLE_IDS: frozenset[int] = frozenset(MESSAGES_BY_NAME[n].id for n in TUPLE_FIELDS)
_TUPLE_GET = {n: itemgetter(*f) for n, f in TUPLE_FIELDS.items()}   # Frame fields -> values
_NO_HEADER = (0, 0, 0, 0)           # header slots of a tuple made from a Frame (not read)
_new_imu = fast_constructor(ImuSample)
_new_mag = fast_constructor(MagSample)
_new_pitot = fast_constructor(PitotSample)
_new_baro = fast_constructor(BaroSample)


def _values_of(sink: Any, name: str) -> Callable[..., None] | None:
    """The sink's ``<name>_values`` when its ``<name>`` is the one defined beside it (the
    Navigator's, which delegates to it; also through a wrapper that passes both on), else None:
    a sink that intercepts ``<name>`` itself gets sample objects."""
    values = getattr(sink, name + "_values", None)
    owner = getattr(values, "__self__", None)
    plain = getattr(sink, name, None)
    if owner is None or getattr(plain, "__self__", None) is not owner:
        return None
    home = next((c for c in type(owner).__mro__ if name + "_values" in c.__dict__), None)
    if home is None or getattr(plain, "__func__", None) is not home.__dict__.get(name):
        return None
    return values


class SampleSink(Protocol):
    """What ingest feeds: the Navigator's ``on_*`` methods."""

    def on_imu(self, sample: ImuSample) -> None: ...
    def on_mag(self, sample: MagSample) -> None: ...
    def on_baro(self, sample: BaroSample) -> None: ...
    def on_pitot(self, sample: PitotSample) -> None: ...
    def on_gps(self, fix: GpsFix) -> None: ...
    def on_pseudoranges(self, raw: Pseudoranges) -> None: ...


def field_scales(message: str) -> dict[str, tuple[float, float]]:
    """``{field: (scale, offset)}`` for every scaled field of ``message`` (spec descriptors)."""
    from protocol_spec.messages import MESSAGES_BY_NAME

    desc = MESSAGES_BY_NAME[message]
    return {f.name: (1.0 if f.scale is None else float(f.scale),
                     0.0 if f.offset is None else float(f.offset))
            for f in desc.fields if f.scale is not None or f.offset is not None}


class TimeUnwrapper:
    """32-bit ``t_us`` → unbounded microseconds, by the half-range rule.

    A step of less than 2^31 µs forward is progress (possibly across a wrap); a step backward of
    less than 2^31 µs is a slightly older frame and does not move the reference.
    """

    __slots__ = ("_last_raw", "_last_us")

    def __init__(self) -> None:
        self._last_raw: int | None = None
        self._last_us = 0

    def unwrap_us(self, t_us: int) -> int:
        raw = int(t_us) & 0xFFFFFFFF
        if self._last_raw is None:
            self._last_raw, self._last_us = raw, raw
            return raw
        delta = ((raw - self._last_raw + HALF_WRAP_US) % WRAP_US) - HALF_WRAP_US
        t = self._last_us + delta
        if delta > 0:
            self._last_raw, self._last_us = raw, t
        return t

    def reset(self) -> None:
        """Forget the reference (the board rebooted: its clock restarted)."""
        self._last_raw = None
        self._last_us = 0


@dataclass(frozen=True)
class CalibrationProfile:
    """Board calibration constants applied by ingest (JSON on disk).

    ``gyro_offset_dps``/``accel_offset_mps2`` are subtracted, then ``*_scale`` multiplies
    (thesis eq. 4.29, diagonal M). ``mag_hard_iron_apm`` and ``mag_soft_iron`` (3×3, row-major)
    correct the field in ingest: ``M · (H − h)`` (for board-level magnetometer constants).
    ``compass`` holds a compass calibration as written by ``insboard calibrate compass``
    (``host.estimators.compass.CompassCalibration`` JSON); the Navigator applies it, not ingest.
    A bare compass-calibration file is accepted as a profile with only ``compass`` set.
    """

    gyro_offset_dps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gyro_scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    accel_offset_mps2: tuple[float, float, float] = (0.0, 0.0, 0.0)
    accel_scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    mag_hard_iron_apm: tuple[float, float, float] = (0.0, 0.0, 0.0)
    mag_soft_iron: tuple[tuple[float, float, float], ...] = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0),
                                                            (0.0, 0.0, 1.0))
    compass: dict[str, Any] | None = field(default=None, compare=False)

    def to_json(self) -> str:
        return json.dumps(asdict(self), indent=2, sort_keys=True)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "CalibrationProfile":
        """Build from a profile dict, or from a compass calibration JSON (hard/soft iron keys)."""
        if not isinstance(data, dict):
            raise ValueError("calibration must be a JSON object")
        kw: dict[str, Any] = {}

        def vec3(key: str) -> tuple[float, float, float]:
            raw = data[key]
            ok = isinstance(raw, list) and len(raw) == 3 and all(
                isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)
                for x in raw)
            if not ok:
                raise ValueError(f"key {key!r}: expected a list of 3 finite numbers, got {raw!r:.60}")
            return (float(raw[0]), float(raw[1]), float(raw[2]))

        for key in ("gyro_offset_dps", "gyro_scale", "accel_offset_mps2", "accel_scale",
                    "mag_hard_iron_apm"):
            if key in data:
                kw[key] = vec3(key)
        soft = data.get("mag_soft_iron")
        if soft is not None:
            try:
                m = np.asarray(soft, dtype=float)
            except (ValueError, TypeError):
                m = np.zeros(0)
            if m.shape != (3, 3) or not np.all(np.isfinite(m)):
                raise ValueError("key 'mag_soft_iron': expected a 3x3 list of finite numbers, "
                                 f"got {soft!r:.60}")
            kw["mag_soft_iron"] = tuple(tuple(float(x) for x in row) for row in m)
        compass = data.get("compass")
        if compass is None and ("hard_iron_apm" in data or "soft_iron" in data):
            compass = data                      # a bare `insboard calibrate compass` file
        if compass is not None:
            if not isinstance(compass, dict):
                raise ValueError("'compass' must be a JSON object")
            from host.estimators.compass import CompassCalibration

            CompassCalibration.from_json(json.dumps(compass))    # validate now
            kw["compass"] = dict(compass)
        return cls(**kw)

    @classmethod
    def load(cls, path: str | Path) -> "CalibrationProfile":
        """Read a profile JSON file; raises ValueError with the file name on bad content."""
        data = read_json(path, "a calibration JSON file", "a calibration profile")
        try:
            return cls.from_dict(data)
        except (ValueError, TypeError, KeyError) as exc:
            raise ValueError(f"{path}: bad calibration file: {exc}") from exc


class Ingest:
    """Turns decoder events into samples and feeds them to ``sink``.

    Call :meth:`on_event` with each codec event (``Frame``; others are ignored), or
    :meth:`on_events` with a batch (also the tuples of ``Decoder(tuples_for=TUPLE_IDS)``).
    Counters: ``counts`` (frames per message name), ``bad_frames`` (frames whose fields did not
    make a sample), the GPS parser's counters in ``gps.counters``.
    """

    def __init__(self, sink: SampleSink, calibration: CalibrationProfile | None = None) -> None:
        self.sink = sink
        self.calibration = calibration or CalibrationProfile()
        self.clock = TimeUnwrapper()
        self.gps = GpsIngest()
        self.counts: dict[str, int] = {}
        self.last_t_s: float = float("nan")
        self.first_t_s: float | None = None       # board time of the first IMU sample
        self.last_status: dict[str, Any] | None = None
        self.last_hello: dict[str, Any] | None = None
        self.bad_frames = 0
        self.board_resets = 0
        self.clipped = {"mag": 0, "pitot": 0}
        cal = self.calibration
        imu = field_scales("imu_raw")
        adc = field_scales("adc_raw")
        air = field_scales("air_data")
        # per-axis affine maps raw count -> calibrated SI, folded: a*raw + b
        gyro = [self._fold(imu[f"gyro_{ax}_raw"], cal.gyro_offset_dps[i], cal.gyro_scale[i],
                           DEG2RAD) for i, ax in enumerate("xyz")]
        accel = [self._fold(imu[f"accel_{ax}_raw"], cal.accel_offset_mps2[i],
                            cal.accel_scale[i], 1.0) for i, ax in enumerate("xyz")]
        self._imu_ab = tuple(v for ab in gyro + accel for v in ab)     # gx a, gx b, gy a, ...
        values = _values_of(sink, "on_imu")
        self._mag_values = _values_of(sink, "on_mag")
        self._pitot_values = _values_of(sink, "on_pitot")
        # both the Navigator's own: one call per ADC sample with both readings
        both = getattr(sink, "on_adc_values", None)
        owner = getattr(self._mag_values, "__self__", None)
        self._adc_values = (both if owner is not None and getattr(both, "__self__", None) is owner
                            and getattr(self._pitot_values, "__self__", None) is owner else None)
        self.health = ImuHealth(values if values is not None else self._emit_imu,
                                gyro_dps_per_lsb=imu["gyro_x_raw"][0],
                                degraded=getattr(sink, "set_imu_degraded", None))
        self._temp = [imu[f"gyro_{ax}_temp_raw"] for ax in "xyz"]
        self._temp_raw: tuple[int, int, int] | None = None
        self._temp_c: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self._mag_ab = tuple(v for ax in "xyz" for v in adc[f"mag_{ax}_adc"])
        self._mag_h = np.asarray(cal.mag_hard_iron_apm, dtype=float)
        self._mag_m = np.asarray(cal.mag_soft_iron, dtype=float)
        self._mag_identity = bool(np.all(self._mag_h == 0.0) and
                                  np.array_equal(self._mag_m, np.eye(3)))
        self._pitot = adc["diff_pressure_adc"]
        self._press = air["pressure_raw"]
        self._ptemp = air["pressure_temp_raw"]
        # name -> (handler, getter): with a getter the handler takes the message tuple
        # (_NO_HEADER + getter(fields) for a Frame), else the fields dict
        self._handlers: dict[str, tuple[Callable[[float, Any], None], Any]] = {
            "imu_raw": (self._on_imu, _TUPLE_GET["imu_raw"]),
            "adc_raw": (self._on_adc, _TUPLE_GET["adc_raw"]),
            "air_data": (self._on_air, _TUPLE_GET["air_data"]),
            "gps_bytes": (self._on_gps_bytes, None), "gps_pps": (self._on_pps, None),
            "status": (self._on_status, None), "hello": (self._on_hello, None),
        }
        self._by_id: list[tuple[str, Callable[[float, tuple], None]] | None] = [None] * 256
        for name in TUPLE_FIELDS:
            self._by_id[MESSAGES_BY_NAME[name].id] = (name, self._handlers[name][0])

    @staticmethod
    def _fold(so: tuple[float, float], cal_offset: float, cal_scale: float,
              unit: float) -> tuple[float, float]:
        scale, offset = so
        return (scale * cal_scale * unit, (offset - cal_offset) * cal_scale * unit)

    def on_event(self, ev: Any) -> None:
        """Handle one decoder event; non-frame events and unknown messages are ignored."""
        try:
            name = ev.name
            fields = ev.fields
            raw = ev.t_us
        except AttributeError:
            return
        counts = self.counts
        counts[name] = counts.get(name, 0) + 1
        entry = self._handlers.get(name)
        if entry is None:
            return
        handler, get = entry
        clock = self.clock
        last = clock._last_raw
        if name == "hello" and last is not None and raw < last and getattr(ev, "seq", 1) == 0:
            # the board rebooted: its clock restarted; keep the host's time base monotonic
            self.board_resets += 1
            self.health.board_reset()
            clock._last_raw, clock._last_us = raw, clock._last_us + RESET_GAP_US
            last = raw
        if last is not None and 0 <= raw - last < HALF_WRAP_US:     # fast path: in order
            t_us = clock._last_us + (raw - last)
            clock._last_raw, clock._last_us = raw, t_us
        else:
            t_us = clock.unwrap_us(raw)
        try:
            handler(t_us * 1e-6, fields if get is None else _NO_HEADER + get(fields))
        except (KeyError, TypeError, ValueError):
            self.bad_frames += 1

    def on_events(self, events: Iterable[Any]) -> list[Any]:
        """:meth:`on_event` for each of ``events`` in order, where a tuple is a frame from
        ``Decoder(tuples_for=TUPLE_IDS)`` (the replay hot path: one call per batch). Returns the
        events that are not frames (corruptions, sequence gaps) for the caller to count."""
        others: list[Any] = []
        by_id = self._by_id
        counts = self.counts
        clock = self.clock
        for ev in events:
            if type(ev) is not tuple:
                if type(ev) is Frame:
                    self.on_event(ev)
                else:
                    others.append(ev)
                continue
            try:
                entry = by_id[ev[1]]
                if entry is None:               # a tuple of another message: as a Frame
                    frame = frame_of_tuple(ev)
                else:
                    raw = ev[3]
                    last = clock._last_raw      # as on_event (these are never a hello)
                    if last is not None and 0 <= raw - last < HALF_WRAP_US:
                        t_us = clock._last_us + (raw - last)
                        clock._last_raw, clock._last_us = raw, t_us
                    else:
                        t_us = clock.unwrap_us(raw)
            except (IndexError, KeyError, TypeError, ValueError):
                self.bad_frames += 1            # not a decoder tuple
                continue
            if entry is None:
                self.on_event(frame)
                continue
            name, handler = entry
            counts[name] = counts.get(name, 0) + 1
            try:
                handler(t_us * 1e-6, ev)
            except (KeyError, TypeError, ValueError):
                self.bad_frames += 1
        return others

    def finish(self) -> None:
        """End of stream: flush the pending GPS epoch."""
        self._gps_out(self.gps.flush())

    def _gps_out(self, items: list) -> None:
        for item in items:
            if isinstance(item, GpsFix):
                self.sink.on_gps(item)
            else:
                handler = getattr(self.sink, "on_pseudoranges", None)
                if handler is not None:
                    handler(item)

    # -- per message -------------------------------------------------------------------------

    # the tuple messages: v = (version, msg_id, seq, t_us, *TUPLE_FIELDS[name])
    def _on_imu(self, t_s: float, v: tuple) -> None:
        _, _, _, _, gx, gy, gz, ax, ay, az, tx, ty, tz, bad = v
        traw = (tx, ty, tz)
        if traw != self._temp_raw:          # temperatures change slowly (round-robin): reuse
            (txa, txb), (tya, tyb), (tza, tzb) = self._temp
            self._temp_raw = traw
            self._temp_c = (txa * tx + txb, tya * ty + tyb, tza * tz + tzb)
        gxa, gxb, gya, gyb, gza, gzb, axa, axb, aya, ayb, aza, azb = self._imu_ab
        self.last_t_s = t_s
        if self.first_t_s is None:
            self.first_t_s = t_s
        self.health.imu(t_s, (gx, gy, gz), (gxa * gx + gxb, gya * gy + gyb, gza * gz + gzb),
                        (ax, ay, az), (axa * ax + axb, aya * ay + ayb, aza * az + azb), bad)

    def _emit_imu(self, t_s: float, gyro: tuple, accel: tuple) -> None:
        self.sink.on_imu(_new_imu(t_s, gyro, accel, self._temp_c))

    def _on_adc(self, t_s: float, v: tuple) -> None:
        _, _, _, _, mx, my, mz, dp = v
        sink = self.sink
        if 0 < mx < 4095 and 0 < my < 4095 and 0 < mz < 4095:
            mxa, mxb, mya, myb, mza, mzb = self._mag_ab
            h = (mxa * mx + mxb, mya * my + myb, mza * mz + mzb)
            if not self._mag_identity:
                h = tuple((self._mag_m @ (np.array(h) - self._mag_h)).tolist())
            both = self._adc_values
            if both is not None and dp < 4095:      # the hot path: both readings, one call
                pa, pb = self._pitot
                both(t_s, h, pa * dp + pb)
                return
            values = self._mag_values
            if values is not None:
                values(t_s, h)
            else:
                sink.on_mag(_new_mag(t_s, h))
        else:
            self.clipped["mag"] += 1
        if dp < 4095:                       # 0 is the front end's floor (no airspeed), not a clip
            pa, pb = self._pitot
            values = self._pitot_values
            if values is not None:
                values(t_s, pa * dp + pb)
            else:
                sink.on_pitot(_new_pitot(t_s, pa * dp + pb))
        else:
            self.clipped["pitot"] += 1

    def _on_air(self, t_s: float, v: tuple) -> None:
        _, _, _, _, p_raw, t_raw = v
        pa, pb = self._press
        ta, tb = self._ptemp
        self.sink.on_baro(_new_baro(t_s, pa * p_raw + pb, ta * t_raw + tb))

    def _on_gps_bytes(self, t_s: float, f: dict[str, Any]) -> None:
        out = self.gps.feed(bytes(f["data"]), t_s)
        if out:
            self._gps_out(out)

    def _on_pps(self, t_s: float, f: dict[str, Any]) -> None:
        out = self.gps.on_pps(t_s, int(f.get("pulse_count", 0)))
        if out:
            self._gps_out(out)

    def _on_status(self, t_s: float, f: dict[str, Any]) -> None:
        self.last_status = dict(f)
        self.health.on_status(t_s, f)

    def _on_hello(self, t_s: float, f: dict[str, Any]) -> None:
        self.last_hello = dict(f)
