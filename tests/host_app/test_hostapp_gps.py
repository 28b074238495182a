"""host.gps_ingest: NMEA/UBX from one byte stream (made with pynmeagps/pyubx2), PPS pairing,
garbage tolerance."""

from __future__ import annotations

import math
import sys
from datetime import timedelta
from pathlib import Path

import numpy as np
import pymap3d
import pytest
from hypothesis import given, strategies as st

sys.path.insert(0, str(Path(__file__).parent))
from hostapp_synth import START_UTC, chunks, gps_epoch_bytes  # noqa: E402

from host.gps_ingest import GpsIngest  # noqa: E402

LAT, LON, ALT = 51.05, 3.72, 60.0


def _epochs(n: int, *, ubx: bool = True, nmea: bool = True, fix: bool = True) -> list[bytes]:
    return [gps_epoch_bytes(START_UTC + timedelta(seconds=k), LAT, LON + k * 1e-4, ALT,
                            (7.0, 1.0, 0.0), ubx=ubx, nmea=nmea, fix=fix) for k in range(n)]


def _feed_stream(gi: GpsIngest, epochs: list[bytes], *, t0: float = 10.0, delay: float = 0.05,
                 chunk: int = 64, pps: bool = True, garbage: bytes = b""):
    fixes = []
    for k, data in enumerate(epochs):
        t_pps = t0 + k
        if pps:
            fixes += gi.on_pps(t_pps, k)
        t = t_pps + delay
        for c in chunks(garbage + data, chunk):
            t += len(c) * 10 / 9600
            fixes += gi.feed(c, t)
    fixes += gi.flush()
    return fixes


def test_ubx_preferred_and_placed_on_the_pps() -> None:
    gi = GpsIngest()
    fixes = _feed_stream(gi, _epochs(3))
    assert [f.t_s for f in fixes] == [10.0, 11.0, 12.0]
    f = fixes[1]
    assert f.source == "ubx" and f.has_fix
    expect = np.array(pymap3d.geodetic2ecef(LAT, LON + 1e-4, ALT))
    np.testing.assert_allclose(f.pos_e_m, expect, atol=0.006)
    vel = np.array(pymap3d.enu2uvw(7.0, 1.0, 0.0, LAT, LON + 1e-4))
    np.testing.assert_allclose(f.vel_e_mps, vel, atol=0.006)
    assert f.pos_acc_m == pytest.approx(5.0) and f.vel_acc_mps == pytest.approx(0.1)
    assert f.utc == START_UTC + timedelta(seconds=1)
    assert f.alt_m == pytest.approx(ALT, abs=1e-3) and f.hdop == pytest.approx(1.1)
    assert gi.counters["nmea_bad"] == gi.counters["ubx_bad"] == 0
    assert gi.counters["epochs_without_pps"] == 0


def test_nmea_only_fallback() -> None:
    fixes = _feed_stream(GpsIngest(), _epochs(2, ubx=False))
    f = fixes[0]
    assert f.source == "nmea" and f.has_fix and f.t_s == 10.0
    np.testing.assert_allclose(f.pos_e_m, pymap3d.geodetic2ecef(LAT, LON, ALT), atol=0.05)
    vel = np.array(pymap3d.enu2uvw(7.0, 1.0, 0.0, LAT, LON))
    np.testing.assert_allclose(f.vel_e_mps, vel, atol=0.01)
    assert f.utc == START_UTC and f.pos_acc_m is None


def test_gst_gives_per_axis_sigmas_with_ubx_and_alone() -> None:
    data = [gps_epoch_bytes(START_UTC + timedelta(seconds=k), LAT, LON, ALT, (7.0, 1.0, 0.0),
                            gst_sigma_ned_m=(1.5, 2.5, 4.0), ubx=ubx) for ubx in (True, False)
            for k in range(2)]
    with_ubx = _feed_stream(GpsIngest(), data[:2])
    alone = _feed_stream(GpsIngest(), data[2:])
    assert with_ubx[0].sigma_ned_m == pytest.approx((1.5, 2.5, 4.0))
    assert with_ubx[0].pos_acc_m == pytest.approx(5.0) and with_ubx[0].pdop == pytest.approx(1.8)
    assert alone[0].source == "nmea" and alone[0].sigma_ned_m == pytest.approx((1.5, 2.5, 4.0))
    assert alone[0].pos_acc_m == pytest.approx(math.sqrt(1.5 ** 2 + 2.5 ** 2 + 4.0 ** 2))


def test_no_fix_epochs() -> None:
    fixes = _feed_stream(GpsIngest(), _epochs(2, fix=False))
    assert len(fixes) == 2 and not any(f.has_fix for f in fixes)
    assert all(f.pos_e_m is None for f in fixes)


def test_epoch_is_released_without_waiting_for_the_next_pulse() -> None:
    gi = GpsIngest()
    eps = _epochs(3)
    _ = _feed_stream(gi, eps[:1])            # learns the epoch's message set, flushed at end
    gi.on_pps(11.0)
    out = []
    for c in chunks(eps[1], 64):
        out += gi.feed(c, 11.3)
    assert len(out) == 1 and out[0].t_s == 11.0


def test_without_pps_the_first_byte_time_is_used_and_counted() -> None:
    gi = GpsIngest()
    fixes = _feed_stream(gi, _epochs(2), pps=False)
    assert gi.counters["epochs_without_pps"] == 2
    assert fixes[0].t_s == pytest.approx(10.05 + 64 * 10 / 9600)


def test_pairing_survives_a_missing_pulse_and_keeps_offset() -> None:
    gi = GpsIngest()
    eps = _epochs(4)
    fixes = []
    for k, data in enumerate(eps):
        if k != 2:                            # pulse 2 lost
            fixes += gi.on_pps(10.0 + k)
        for c in chunks(data):
            fixes += gi.feed(c, 10.0 + k + 0.4)
    fixes += gi.flush()
    assert [f.t_s for f in fixes] == [10.0, 11.0, 12.4, 13.0]
    assert gi.counters["epochs_without_pps"] == 1


def test_garbage_corruption_and_truncation_are_counted_not_fatal() -> None:
    eps = _epochs(4)
    bad = bytearray(eps[1])
    bad[20] ^= 0x55                                   # breaks the GGA checksum
    ubx_at = bytes(bad).index(b"\xb5\x62")
    bad[ubx_at + 20] ^= 0xFF                          # breaks the UBX checksum
    eps[1] = bytes(bad)
    eps[2] = eps[2][:30] + eps[2][200:]               # a sentence cut short
    gi = GpsIngest()
    fixes = _feed_stream(gi, eps, garbage=b"\x01\x02garbage\xb5\x00\xff$")
    assert gi.counters["nmea_bad"] >= 2 and gi.counters["ubx_bad"] >= 1
    assert gi.counters["bytes_discarded"] > 0
    good = [f for f in fixes if f.t_s in (10.0, 13.0)]
    assert len(good) == 2 and all(f.source == "ubx" and f.has_fix for f in good)


@given(st.lists(st.integers(1, 97), min_size=1, max_size=40))
def test_chunking_does_not_change_fixes(sizes: list[int]) -> None:
    eps = _epochs(3)
    ref = _feed_stream(GpsIngest(), eps)
    gi = GpsIngest()
    out = []
    for k, data in enumerate(eps):
        out += gi.on_pps(10.0 + k)
        i, j = 0, 0
        while i < len(data):
            n = sizes[j % len(sizes)]
            out += gi.feed(data[i:i + n], 10.0 + k + 0.05)
            i, j = i + n, j + 1
    out += gi.flush()
    assert [(f.t_s, f.source, tuple(f.pos_e_m)) for f in out] == \
        [(f.t_s, f.source, tuple(f.pos_e_m)) for f in ref]


@given(st.binary(max_size=400), st.integers(0, 3))
def test_random_bytes_never_raise(junk: bytes, where: int) -> None:
    eps = _epochs(3)
    eps.insert(where, junk)
    gi = GpsIngest()
    for k, data in enumerate(eps):
        gi.on_pps(float(k))
        gi.feed(data, k + 0.1)
    gi.flush()
    assert len(gi._buf) <= 16384


def test_raw_measurements_with_satellite_states() -> None:
    from pyubx2 import UBXMessage

    from emulator.gps.constellation import WalkerConstellation
    from emulator.gps.ephemeris_output import rxm_eph
    from emulator.gps.navmsg import hand_over_word, subframe_words
    from host.gnss.ephemeris import satellite_state
    from host.samples import Pseudoranges

    base = _epochs(1)[0]
    tow_ms = UBXReader_parse(base).iTOW
    rows = {"cpMes_01": 1.5e6, "prMes_01": 2.1e7, "doMes_01": -1200.5, "sv_01": 5, "mesQI_01": 7,
            "cno_01": 40, "lli_01": 0, "cpMes_02": 2.5e6, "prMes_02": 2.2e7, "doMes_02": 300.25,
            "sv_02": 9, "mesQI_02": 7, "cno_02": 41, "lli_02": 0}
    ephs = WalkerConstellation(6, 5, 1).ephemerides
    eset = ephs.for_block(ephs.block_of(2300 * 604_800 + tow_ms / 1000))
    eph5 = rxm_eph(5, hand_over_word(tow_ms / 1000), subframe_words(eset, 4))   # PRN 5 only
    gi = GpsIngest()
    out = gi.on_pps(10.0)
    for k in range(2):                          # two epochs: the second is released on its own
        raw = UBXMessage("RXM", "RXM-RAW", 0, iTOW=tow_ms + 1000 * k, week=2300, numSV=2,
                         **rows).serialize()
        data = _epochs(2)[k] + raw
        if k:
            out += gi.on_pps(11.0)
        for c in chunks((eph5 if k else b"") + data):
            out += gi.feed(c, 10.0 + k + 0.3)
    out += gi.flush()
    prs = [o for o in out if isinstance(o, Pseudoranges)]
    assert len(prs) == 2 and gi.counters["ubx_bad"] == 0 and gi.counters["ephemerides"] == 1
    assert prs[0].sat_pos_e_m is None and prs[0].sv_ids.tolist() == [5, 9]   # no ephemeris yet
    p = prs[1]
    assert p.t_s == 11.0 and p.sv_ids.tolist() == [5]          # PRN 9 has no ephemeris
    np.testing.assert_allclose(p.pseudorange_m, [2.1e7])
    np.testing.assert_allclose(p.doppler_hz, [-1200.5], rtol=1e-6)
    # evaluated at the transmission time tow - (PSR + c dt_sv) / c
    t_tx = (tow_ms + 1000) / 1000 - 2.1e7 / 299_792_458.0 - p.sat_clock_m[0] / 299_792_458.0
    st = satellite_state(gi.ephemerides.get(5, t_tx), t_tx)
    np.testing.assert_allclose(p.sat_pos_e_m[0], st.pos_e_m, atol=1e-3)
    np.testing.assert_allclose(p.sat_clock_m[0], 299_792_458.0 * st.clock_s)


def UBXReader_parse(epoch: bytes):
    from pyubx2 import UBXReader

    return UBXReader.parse(epoch[epoch.index(b"\xb5\x62"):])


def test_direct_nav_sol_parse_equals_pyubx2():
    """The hot-path NAV-SOL parser gives pyubx2's attributes; a bad checksum or another message
    is left to pyubx2 (None)."""
    import random

    from pyubx2 import UBXMessage, UBXReader

    from host.gps_ingest import _parse_nav_sol

    rng = random.Random(3)
    for _ in range(50):
        b = UBXMessage("NAV", "NAV-SOL", 0, iTOW=rng.randrange(2 ** 32),
                       fTOW=rng.randrange(-2 ** 31, 2 ** 31), week=rng.randrange(-2 ** 15, 2 ** 15),
                       gpsFix=rng.randrange(256), flags=rng.randrange(16),
                       ecefX=rng.randrange(-2 ** 31, 2 ** 31), ecefY=rng.randrange(-9, 9),
                       ecefZ=rng.randrange(-2 ** 31, 2 ** 31), pAcc=rng.randrange(2 ** 32),
                       ecefVX=rng.randrange(-999, 999), ecefVY=-2, ecefVZ=3,
                       sAcc=rng.randrange(2 ** 32), pDOP=rng.randrange(65536) * 0.01,
                       numSV=rng.randrange(256)).serialize()
        ref, fast = UBXReader.parse(b), _parse_nav_sol(b)
        names = [k for k in vars(ref) if not k.startswith("_")]
        assert len(names) == 20
        assert {k: getattr(fast, k) for k in names} == {k: getattr(ref, k) for k in names}
        assert fast.identity == ref.identity == "NAV-SOL"
        assert _parse_nav_sol(b[:-1] + bytes([b[-1] ^ 1])) is None
        assert _parse_nav_sol(b[:20]) is None
    other = UBXMessage("NAV", "NAV-VELNED", 0).serialize()
    assert _parse_nav_sol(other) is None


def test_direct_gga_parse_equals_pynmeagps():
    """The hot-path GGA parser gives pynmeagps's attributes whenever it takes a sentence (the
    plain form with a valid checksum); anything else (corrupted bytes included) is left to
    pynmeagps (None)."""
    import random
    from datetime import time as dtime

    from pynmeagps import NMEAMessage, NMEAReader

    from host.gps_ingest import _parse_gga

    rng = random.Random(4)
    taken = 0
    for _ in range(400):
        lat, lon = rng.uniform(-90, 90), rng.uniform(-180, 180)
        b = NMEAMessage("GP", "GGA", 0, time=dtime(rng.randrange(24), rng.randrange(60),
                                                   rng.randrange(60), rng.randrange(100) * 10000),
                        lat=lat, NS="N" if lat >= 0 else "S", lon=lon, EW="E" if lon >= 0 else "W",
                        quality=rng.randrange(7), numSV=rng.randrange(30),
                        HDOP=round(rng.uniform(0, 50), 2), alt=round(rng.uniform(-400, 9000), 3),
                        altUnit="M", sep=round(rng.uniform(-100, 100), 3), sepUnit="M",
                        diffAge="", diffStation="").serialize()
        corrupt = rng.random() < 0.3
        if corrupt:
            j = rng.randrange(len(b))
            b = b[:j] + bytes([rng.randrange(32, 127)]) + b[j + 1:]
        fast = _parse_gga(b)
        if fast is None:
            assert corrupt
            continue
        taken += 1
        ref = NMEAReader.parse(b)
        names = [k for k in vars(ref) if not k.startswith("_")]
        assert {k: getattr(fast, k) for k in names} == {k: getattr(ref, k) for k in names}
        assert (fast.msgID, fast.identity) == (ref.msgID, ref.identity)
    assert taken > 250
