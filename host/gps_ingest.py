"""The GPS receiver's mixed NMEA/UBX byte stream (``gps_bytes`` frames) → one ``GpsFix`` per epoch.

A small splitter finds messages in the stream (NMEA: ``$`` … ``\\n``; UBX: ``B5 62`` class id
length … checksum) and hands each to its library's parser (pynmeagps, pyubx2), which verifies
the checksum. Anything else is garbage: discarded and counted, never fatal.

Epochs: messages that carry a time (GGA, RMC, UBX NAV-SOL) name the epoch's UTC second;
untimed ones (VTG, GSA, GSV) join the open epoch. An epoch is finished when a message of another
epoch arrives, when the next time pulse (``gps_pps``) arrives, or as soon as it holds every kind
of message the previous epoch held (so a fix is not held back a whole second).

Timing (ARCHITECTURE.md "GPS timing"): the epoch is placed at the board time of its PPS edge:
the first epoch pairs with the last PPS received before the epoch's first byte (within 1 s);
that fixes the offset UTC − board time, and later epochs take the PPS nearest their predicted
edge (within 0.2 s). Without a matching pulse ``t_s`` is the reception time of the epoch's first
chunk (``epochs_without_pps`` counts those).

Position preference: UBX NAV-SOL (ECEF cm, cm/s, pAcc, sAcc, pDOP), else GGA (+ RMC/VTG speed and
course, vertical velocity 0). NMEA GST (the receiver's per-axis 1-σ latitude, longitude and
altitude error estimates) gives ``GpsFix.sigma_ned_m`` with either; without NAV-SOL its 3-D
root-sum-square is the fix's ``pos_acc_m``. GSA/GSV are never parsed, and once the stream has carried a
NAV-SOL, RMC and VTG are not parsed either (their content is in NAV-SOL; this halves the
parsing cost); GGA still is (HDOP, MSL height + geoid separation).

Raw data (the ``raw`` GPS preset): UBX RXM-RAW (pseudorange, Doppler per satellite) gives a
``Pseudoranges`` per epoch (same ``t_s`` as its fix), with the Klobuchar coefficients of the
latest subframe 4 page 18 (UBX RXM-SFRB); UBX RXM-EPH broadcast ephemerides (kept in a
``host.gnss.ephemeris.EphemerisStore`` as they arrive, in any epoch) give each satellite's state
and clock (``sat_pos_e_m`` …, see ``Pseudoranges``). GPS − UTC = 18 s (leap seconds since 2017-01-01).
"""

from __future__ import annotations

import math
import re
import struct
from collections import deque
from dataclasses import dataclass, field
from datetime import date, datetime, time, timedelta, timezone
from typing import Any

import numpy as np
import pymap3d
from pynmeagps import NMEAReader
from pynmeagps.nmeahelpers import calc_checksum as calc_nmea_checksum
from pynmeagps.nmeahelpers import dmm2ddd
from pyubx2 import UBXReader
from pyubx2.ubxhelpers import calc_checksum as calc_ubx_checksum
from pyubx2.ubxtypes_core import SCALROUND

from host.gnss.ephemeris import EphemerisError, EphemerisStore, from_rxm_eph, satellite_state
from host.gnss.klobuchar import from_page18
from host.samples import GpsFix, Pseudoranges

GPS_UTC_LEAP_S = 18          # valid from 2017-01-01 (IERS Bulletin C)
GPS_EPOCH = datetime(1980, 1, 6, tzinfo=timezone.utc)
KNOT_MPS = 1852.0 / 3600.0
MAX_NMEA_BYTES = 120         # NMEA 0183 caps sentences at 82; allow proprietary slack
MAX_UBX_PAYLOAD = 4096
MAX_BUFFER_BYTES = 16384
PPS_MATCH_S = 0.2
FIRST_PAIR_WINDOW_S = 1.0
TIMED = ("GGA", "RMC", "NAV-SOL", "RXM-RAW")
USED = ("GGA", "RMC", "VTG", "GST", "NAV-SOL", "RXM-RAW")
C_MPS = 299_792_458.0
SKIP_NMEA = (b"GSA", b"GSV", b"GLL", b"ZDA", b"TXT")   # not needed for a fix: skip the parse
SKIP_NMEA_WITH_UBX = (b"RMC", b"VTG")   # NAV-SOL carries velocity and (week) date


_NAV_SOL = struct.Struct("<IihBBiiiIiiiIHBBI")
_NAV_SOL_FIELDS = ("iTOW", "fTOW", "week", "gpsFix", "flags", "ecefX", "ecefY", "ecefZ", "pAcc",
                   "ecefVX", "ecefVY", "ecefVZ", "sAcc", "pDOP", "reserved1", "numSV",
                   "reserved2")


class _NavSol:
    """A UBX NAV-SOL parsed directly (the one UBX message of every epoch, the hot path):
    the attributes pyubx2's UBXMessage gives it (pDOP scaled as pyubx2 rounds it)."""

    identity = "NAV-SOL"

    def __init__(self, values: tuple) -> None:
        for name, v in zip(_NAV_SOL_FIELDS, values):
            setattr(self, name, v)
        flags = self.flags
        del self.flags
        self.gpsfixOK, self.diffSoln = flags & 1, (flags >> 1) & 1
        self.wknSet, self.towSet = (flags >> 2) & 1, (flags >> 3) & 1
        self.pDOP = round(self.pDOP * 0.01, SCALROUND)


def _parse_nav_sol(raw: bytes) -> _NavSol | None:
    """NAV-SOL of a whole UBX frame with a valid checksum, else None (then pyubx2 parses it,
    and rejects it when it is bad)."""
    if len(raw) != 60 or raw[2] != 0x01 or raw[3] != 0x06 or raw[4] != 52 or raw[5] != 0:
        return None
    if calc_ubx_checksum(raw[2:58]) != raw[58:60]:     # Fletcher-8 over class … payload
        return None
    return _NavSol(_NAV_SOL.unpack_from(raw, 6))


_GGA_FIELDS = re.compile(
    rb"\$([A-Z]{2})GGA,(\d{6}\.\d{2}),(\d{4,}\.\d+),([NS]),(\d{5,}\.\d+),([EW]),(\d),(\d+),"
    rb"(\d+(?:\.\d+)?),(-?\d+(?:\.\d+)?),M,(-?\d+(?:\.\d+)?),M,,\*([0-9A-Fa-f]{2})\r\n")


class _Gga:
    """A plain NMEA GGA parsed directly (one per epoch, the hot path): the attributes
    pynmeagps gives it, through pynmeagps's own lat/lon conversion."""

    msgID = "GGA"
    altUnit = sepUnit = "M"
    diffAge = diffStation = ""

    def __init__(self, m: re.Match) -> None:
        g = m.groups()
        self.talker = g[0].decode()
        self.identity = self.talker + "GGA"
        hms = g[1]
        self.time = time(int(hms[0:2]), int(hms[2:4]), int(hms[4:6]), int(hms[7:9]) * 10000)
        self.NS, self.EW = g[3].decode(), g[5].decode()
        lat, lon = abs(dmm2ddd(g[2].decode())), abs(dmm2ddd(g[4].decode()))
        self.lat = -lat if self.NS == "S" else lat
        self.lon = -lon if self.EW == "W" else lon
        self.quality, self.numSV = int(g[6]), int(g[7])
        self.HDOP, self.alt, self.sep = float(g[8]), float(g[9]), float(g[10])


def _parse_gga(raw: bytes) -> _Gga | None:
    """A GGA sentence of the plain form (every field given, time hhmmss.ss in range, no
    differential fields) with a valid checksum, else None (then pynmeagps parses it)."""
    m = _GGA_FIELDS.fullmatch(raw)
    if m is None:
        return None
    hms = m.group(2)
    if not (int(hms[0:2]) < 24 and int(hms[2:4]) < 60 and int(hms[4:6]) < 60):
        return None
    check = calc_nmea_checksum(raw[1:raw.index(b"*")].decode())
    return _Gga(m) if check == m.group(12).decode().upper() else None


def _num(value: Any) -> float | None:
    """A finite float or None (pynmeagps gives '' for empty fields)."""
    if value is None or value == "":
        return None
    try:
        v = float(value)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def _tod_s(t: time) -> float:
    return t.hour * 3600.0 + t.minute * 60.0 + t.second + t.microsecond * 1e-6


@dataclass
class _Epoch:
    key_ms: int                       # UTC time of day, ms
    first_rx_s: float
    msgs: dict[str, Any] = field(default_factory=dict)


class GpsIngest:
    """Stateful parser: :meth:`feed` bytes and :meth:`on_pps` pulses, get finished fixes back."""

    def __init__(self, leap_s: int = GPS_UTC_LEAP_S) -> None:
        self.leap_s = leap_s
        self._buf = bytearray()
        self._chunks: deque[tuple[int, float]] = deque()   # (absolute end offset, rx t_s)
        self._base = 0                                     # absolute offset of _buf[0]
        self._pps: deque[float] = deque(maxlen=8)
        self._utc_minus_board_s: float | None = None
        self._epoch: _Epoch | None = None
        self._expected: frozenset[str] = frozenset()
        self._last_date: date | None = None
        self._ubx_mode = False          # set once a NAV-SOL parsed: RMC/VTG are then skipped
        self.ephemerides = EphemerisStore()
        self.iono = None                # Klobuchar coefficients of the latest page 18 (RXM-SFRB)
        self.counters: dict[str, int] = {
            "nmea_ok": 0, "nmea_bad": 0, "nmea_skipped": 0, "ubx_ok": 0, "ubx_bad": 0, "bytes_discarded": 0,
            "epochs": 0, "fixes": 0, "epochs_without_pps": 0, "pps": 0, "untimed_orphans": 0, "raw_epochs": 0,
            "ephemerides": 0, "ephemeris_bad": 0,
        }

    # -- input --------------------------------------------------------------------------------

    def feed(self, data: bytes, t_s: float) -> list[GpsFix | Pseudoranges]:
        """Add bytes received at board time ``t_s``; return what the finished epochs gave (a
        ``GpsFix`` each, followed by its ``Pseudoranges`` when the stream carries RXM-RAW)."""
        out: list[GpsFix | Pseudoranges] = []
        if not data:
            return out
        self._buf += data
        self._chunks.append((self._base + len(self._buf), t_s))
        for kind, msg, rx_s in self._split():
            self._on_message(kind, msg, rx_s, out)
        if len(self._buf) > MAX_BUFFER_BYTES:          # cannot happen with the splitter's caps
            self._discard(len(self._buf))
        return out

    def on_pps(self, t_s: float, pulse_count: int = 0) -> list[GpsFix | Pseudoranges]:
        """A time pulse at board time ``t_s``: it starts a new second, so finish the open epoch."""
        self.counters["pps"] += 1
        out: list[GpsFix] = []
        if self._epoch is not None:
            out.extend(self._finish())
        self._pps.append(t_s)
        return out

    def flush(self) -> list[GpsFix | Pseudoranges]:
        """End of stream: finish the open epoch."""
        return self._finish() if self._epoch is not None else []

    # -- splitting ----------------------------------------------------------------------------

    def _rx_time(self, abs_offset: int) -> float:
        for end, t in self._chunks:
            if abs_offset < end:
                return t
        return self._chunks[-1][1]

    def _discard(self, n: int) -> None:
        if n <= 0:
            return
        del self._buf[:n]
        self._base += n
        while self._chunks and self._chunks[0][0] <= self._base and len(self._chunks) > 1:
            self._chunks.popleft()

    def _split(self):
        buf = self._buf
        while buf:
            i_n = buf.find(b"$")
            i_u = buf.find(b"\xb5\x62")
            cands = [i for i in (i_n, i_u) if i >= 0]
            if not cands:
                keep = 1 if buf[-1:] == b"\xb5" else 0   # maybe the first sync byte of UBX
                self.counters["bytes_discarded"] += len(buf) - keep
                self._discard(len(buf) - keep)
                return
            start = min(cands)
            if start:
                self.counters["bytes_discarded"] += start
                self._discard(start)
            if buf[0:1] == b"$":
                end = buf.find(b"\n", 1, MAX_NMEA_BYTES + 1)
                nxt = min((i for i in (buf.find(b"$", 1, MAX_NMEA_BYTES + 1),
                                       buf.find(b"\xb5\x62", 1, MAX_NMEA_BYTES + 1)) if i > 0),
                          default=-1)
                if 0 < nxt < (end if end >= 0 else MAX_NMEA_BYTES + 1):
                    self.counters["nmea_bad"] += 1        # a sentence cut short by another
                    self._discard(nxt)
                    continue
                if end < 0:
                    if len(buf) > MAX_NMEA_BYTES:
                        self.counters["nmea_bad"] += 1
                        self._discard(1)
                        continue
                    return
                raw = bytes(buf[:end + 1])
                rx = self._rx_time(self._base)
                self._discard(end + 1)
                yield "nmea", raw, rx
            else:
                if len(buf) < 6:
                    return
                length = buf[4] | (buf[5] << 8)
                if length > MAX_UBX_PAYLOAD:
                    self.counters["ubx_bad"] += 1
                    self._discard(2)
                    continue
                total = 8 + length
                if len(buf) < total:
                    return
                raw = bytes(buf[:total])
                rx = self._rx_time(self._base)
                self._discard(total)
                yield "ubx", raw, rx

    # -- messages -----------------------------------------------------------------------------

    def _on_message(self, kind: str, raw: bytes, rx_s: float, out: list[GpsFix]) -> None:
        if kind == "nmea" and (raw[3:6] in SKIP_NMEA or
                               (self._ubx_mode and raw[3:6] in SKIP_NMEA_WITH_UBX)):
            self.counters["nmea_skipped"] += 1           # not needed: not parsed (speed)
            return
        try:
            msg = (_parse_gga(raw) or NMEAReader.parse(raw) if kind == "nmea" else
                   _parse_nav_sol(raw) or UBXReader.parse(raw))
        except Exception:  # noqa: BLE001 - both libraries raise assorted errors on garbage
            msg = None
        if msg is None:
            self.counters[f"{kind}_bad"] += 1
            return
        self.counters[f"{kind}_ok"] += 1
        ident = msg.msgID if kind == "nmea" else msg.identity
        if ident == "RXM-EPH":
            self._on_ephemeris(msg)
            return
        if ident == "RXM-SFRB":               # a raw subframe: page 18 gives the ionosphere
            payload = bytes(msg.payload)
            if len(payload) == 42:
                k = from_page18(list(struct.unpack_from("<10I", payload, 2)))
                if k is not None:
                    self.iono = k
            return
        if ident not in USED:
            return
        if ident == "NAV-SOL":
            self._ubx_mode = True
        key = self._epoch_key_ms(ident, msg)
        if key is None:                                 # untimed: joins the open epoch
            if self._epoch is None:
                self.counters["untimed_orphans"] += 1
                return
            self._epoch.msgs.setdefault(ident, msg)
        else:
            if self._epoch is not None and self._epoch.key_ms != key:
                out.extend(self._finish())
            if self._epoch is None:
                self._epoch = _Epoch(key, rx_s)
            self._epoch.msgs.setdefault(ident, msg)
        if self._expected and self._expected <= self._epoch.msgs.keys():
            out.extend(self._finish())

    def _on_ephemeris(self, msg: Any) -> None:
        """An RXM-EPH: store its data set (a bad one is counted, never fatal)."""
        try:
            eph = from_rxm_eph(bytes(msg.payload))
        except (EphemerisError, TypeError, ValueError):
            self.counters["ephemeris_bad"] += 1
            return
        if eph is not None and self.ephemerides.add(eph):
            self.counters["ephemerides"] += 1

    def _epoch_key_ms(self, ident: str, msg: Any) -> int | None:
        if ident in ("NAV-SOL", "RXM-RAW"):
            tow_ms = _num(getattr(msg, "iTOW", None))
            if tow_ms is None:
                return None
            utc_tod = ((tow_ms + (_num(getattr(msg, "fTOW", 0)) or 0.0) * 1e-6) * 1e-3
                       - self.leap_s) % 86400.0
            return int(round(utc_tod * 1000.0)) % 86_400_000
        t = getattr(msg, "time", None)
        if isinstance(t, time):
            return int(round(_tod_s(t) * 1000.0)) % 86_400_000
        return None

    # -- epochs -------------------------------------------------------------------------------

    def _place(self, ep: _Epoch) -> float | None:
        """Board time of the epoch's PPS edge, or None."""
        utc_tod = ep.key_ms * 1e-3
        if self._utc_minus_board_s is not None:
            best, best_d = None, PPS_MATCH_S
            for t in self._pps:
                d = abs(((utc_tod - self._utc_minus_board_s - t) + 43200.0) % 86400.0 - 43200.0)
                if d <= best_d:
                    best, best_d = t, d
            if best is not None:
                self._utc_minus_board_s = utc_tod - best
                return best
        cands = [t for t in self._pps if t <= ep.first_rx_s < t + FIRST_PAIR_WINDOW_S]
        if cands:
            best = cands[-1]
            self._utc_minus_board_s = utc_tod - best
            return best
        return None

    def _finish(self) -> list[GpsFix | Pseudoranges]:
        ep, self._epoch = self._epoch, None
        if ep is None:
            return []
        self.counters["epochs"] += 1
        kinds = frozenset(ep.msgs.keys())
        self._expected = kinds - {"RMC", "VTG"} if self._ubx_mode else kinds
        t_pps = self._place(ep)
        if t_pps is None:
            self.counters["epochs_without_pps"] += 1
        t_s = ep.first_rx_s if t_pps is None else t_pps
        fix = self._build(ep, t_s)
        if fix.has_fix:
            self.counters["fixes"] += 1
        out: list[GpsFix | Pseudoranges] = [fix]
        raw = self._raw_measurements(ep, t_s)
        if raw is not None:
            self.counters["raw_epochs"] += 1
            out.append(raw)
        return out

    def _raw_measurements(self, ep: _Epoch, t_s: float) -> Pseudoranges | None:
        """RXM-RAW pseudoranges/Doppler, with satellite states from the stored ephemerides."""
        raw = ep.msgs.get("RXM-RAW")
        if raw is None:
            return None
        n = int(_num(getattr(raw, "numSV", 0)) or 0)
        if n == 0:
            return None
        sv = np.array([int(getattr(raw, f"sv_{i:02d}")) for i in range(1, n + 1)])
        pr = np.array([float(getattr(raw, f"prMes_{i:02d}")) for i in range(1, n + 1)])
        do = np.array([float(getattr(raw, f"doMes_{i:02d}")) for i in range(1, n + 1)])
        tow_s = float(raw.iTOW) * 1e-3
        states, keep = [], []
        for k, (prn, psr) in enumerate(zip(sv, pr)):
            eph = self.ephemerides.get(int(prn), tow_s)
            if eph is None or not math.isfinite(psr):
                continue
            t_tx = tow_s - psr / C_MPS
            st = satellite_state(eph, t_tx)
            states.append(satellite_state(eph, t_tx - st.clock_s))
            keep.append(k)
        if not keep:
            return Pseudoranges(t_s, tow_s, sv, pr, do, None, iono=self.iono)
        idx = np.array(keep)
        return Pseudoranges(t_s, tow_s, sv[idx], pr[idx], do[idx],
                            np.array([s.pos_e_m for s in states]),
                            np.array([s.vel_e_mps for s in states]),
                            C_MPS * np.array([s.clock_s for s in states]),
                            C_MPS * np.array([s.clock_rate for s in states]), self.iono)

    def _utc(self, ep: _Epoch) -> datetime | None:
        rmc = ep.msgs.get("RMC")
        if rmc is not None and isinstance(getattr(rmc, "date", None), date):
            self._last_date = rmc.date
        sol = ep.msgs.get("NAV-SOL")
        if sol is not None and _num(getattr(sol, "week", None)):
            gps_ms = round(sol.iTOW + (_num(getattr(sol, "fTOW", 0)) or 0.0) * 1e-6)
            return GPS_EPOCH + timedelta(weeks=int(sol.week),
                                         milliseconds=gps_ms - 1000 * self.leap_s)
        if self._last_date is not None:
            tod = ep.key_ms * 1e-3
            return datetime.combine(self._last_date, time(tzinfo=timezone.utc)) + \
                timedelta(seconds=tod)
        return None

    def _build(self, ep: _Epoch, t_s: float) -> GpsFix:
        gga, rmc, vtg, sol = (ep.msgs.get(k) for k in ("GGA", "RMC", "VTG", "NAV-SOL"))
        sig = self._gst_sigmas(ep.msgs.get("GST"))
        lat = lon = alt = hdop = None
        num_sv = 0
        nmea_fix = False
        if gga is not None:
            lat, lon, hdop = _num(gga.lat), _num(gga.lon), _num(gga.HDOP)
            h_msl, sep = _num(gga.alt), _num(gga.sep)
            alt = None if h_msl is None else h_msl + (sep or 0.0)
            num_sv = int(_num(gga.numSV) or 0)
            nmea_fix = (_num(gga.quality) or 0) > 0 and lat is not None and lon is not None
        elif rmc is not None:
            lat, lon = _num(rmc.lat), _num(rmc.lon)
            nmea_fix = getattr(rmc, "status", "") == "A" and lat is not None and lon is not None
        utc = self._utc(ep)
        if sol is not None:
            gps_fix = int(_num(sol.gpsFix) or 0)
            has_fix = gps_fix in (2, 3, 4)
            pos = np.array([sol.ecefX, sol.ecefY, sol.ecefZ], dtype=float) * 0.01
            vel = np.array([sol.ecefVX, sol.ecefVY, sol.ecefVZ], dtype=float) * 0.01
            if has_fix and (lat is None or alt is None):
                lat, lon, alt = (float(v) for v in pymap3d.ecef2geodetic(*pos))
            return GpsFix(t_s=t_s, utc=utc, has_fix=has_fix, pos_e_m=pos if has_fix else None,
                          vel_e_mps=vel if has_fix else None, lat_deg=lat, lon_deg=lon,
                          alt_m=alt, num_sv=int(_num(sol.numSV) or num_sv),
                          hdop=hdop, pos_acc_m=float(sol.pAcc) * 0.01,
                          vel_acc_mps=float(sol.sAcc) * 0.01, source="ubx", sigma_ned_m=sig,
                          pdop=_num(getattr(sol, "pDOP", None)))
        pos = vel = None
        if nmea_fix and alt is not None:
            pos = np.array(pymap3d.geodetic2ecef(lat, lon, alt), dtype=float)
            vel = self._nmea_velocity(lat, lon, rmc, vtg)
        return GpsFix(t_s=t_s, utc=utc, has_fix=pos is not None, pos_e_m=pos, vel_e_mps=vel,
                      lat_deg=lat, lon_deg=lon, alt_m=alt, num_sv=num_sv, hdop=hdop,
                      pos_acc_m=None if sig is None else math.sqrt(sum(x * x for x in sig)),
                      vel_acc_mps=None, source="nmea", sigma_ned_m=sig)

    @staticmethod
    def _gst_sigmas(gst: Any) -> tuple[float, float, float] | None:
        """GST's (σ_lat, σ_lon, σ_alt) [m] when all three are given and positive."""
        if gst is None:
            return None
        v = [_num(getattr(gst, k, None)) for k in ("stdLat", "stdLong", "stdAlt")]
        if any(x is None or not x > 0 for x in v):
            return None
        return (v[0], v[1], v[2])

    @staticmethod
    def _nmea_velocity(lat: float, lon: float, rmc: Any, vtg: Any) -> np.ndarray | None:
        speed = course = None
        if rmc is not None:
            speed, course = _num(rmc.spd), _num(rmc.cog)
            speed = None if speed is None else speed * KNOT_MPS
        if (speed is None or course is None) and vtg is not None:
            course = _num(vtg.cogt)
            kmh, kn = _num(vtg.sogk), _num(vtg.sogn)
            speed = kmh / 3.6 if kmh is not None else (None if kn is None else kn * KNOT_MPS)
        if speed is None:
            return None
        c = math.radians(course or 0.0)
        east, north = speed * math.sin(c), speed * math.cos(c)
        return np.array(pymap3d.enu2uvw(east, north, 0.0, lat, lon), dtype=float)
