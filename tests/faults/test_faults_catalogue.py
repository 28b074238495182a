"""Fault files: every kind parses with its exact parameter names; every bad file is one line
(FaultFileError) naming what is wrong; the schedule check (overlaps, the scenario's end)."""

import math
from pathlib import Path

import pytest
from hypothesis import given, settings, strategies as st

from emulator.faults import KINDS, FaultFileError, check_schedule, load_faults

ALL_KINDS = Path(__file__).parents[2] / "examples/faults/all-kinds.toml"


def _load(tmp_path, text, end_s=None):
    f = tmp_path / "f.toml"
    f.write_text(text, encoding="utf-8")
    return load_faults(str(f), end_s)


def test_example_file_has_every_kind_and_fits_the_drive():
    faults = load_faults(str(ALL_KINDS), 600.0)
    assert sorted({f.kind for f in faults}) == sorted(KINDS)
    assert [f.at_s for f in faults] == sorted(f.at_s for f in faults)


def test_parameters_and_defaults(tmp_path):
    fs = _load(tmp_path, '[[fault]]\nkind = "uart_bit_errors"\nat_s = 1\nduration_s = 2\nber = 1e-4\n'
                         '[[fault]]\nkind = "gps_jam"\nat_s = 0\nduration_s = 5\nsatellites = 3\n')
    assert [f.kind for f in fs] == ["gps_jam", "uart_bit_errors"]
    assert fs[1].get("uart") == "uart1" and fs[1].end_s == 3.0 and fs[0].get("satellites") == 3
    assert fs[0].index == 2 and fs[1].index == 1


BAD = [
    ('[[fault]]\nkind = "meteor"\nat_s = 1\n', "meteor"),
    ('[[fault]]\nkind = "brownout"\nat_s = 1\nvolts = 2\n', "unknown key"),
    ('[[fault]]\nkind = "gps_glitch"\nat_s = 1\nduration_s = 2\n', "needs jump_m"),
    ('[[fault]]\nkind = "gps_glitch"\nat_s = 1\nduration_s = 0\njump_m = 5\n', "duration_s"),
    ('[[fault]]\nkind = "gps_glitch"\nat_s = 1\nduration_s = -3\njump_m = 5\n', "duration_s"),
    ('[[fault]]\nkind = "gps_glitch"\nat_s = 1\nduration_s = nan\njump_m = 5\n', "finite"),
    ('[[fault]]\nkind = "gps_glitch"\nat_s = 1\nduration_s = inf\njump_m = 5\n', "finite"),
    ('[[fault]]\nkind = "gps_glitch"\nat_s = 1\nduration_s = true\njump_m = 5\n', "number"),
    ('[[fault]]\nkind = "gps_glitch"\nat_s = nan\nduration_s = 1\njump_m = 5\n', "at_s"),
    ('[[fault]]\nkind = "gps_glitch"\nat_s = inf\nduration_s = 1\njump_m = 5\n', "at_s"),
    ('[[fault]]\nkind = "gps_glitch"\nat_s = false\nduration_s = 1\njump_m = 5\n', "at_s"),
    ('[[fault]]\nkind = "brownout"\n', "at_s is missing"),
    ('[[fault]]\nkind = "rail_droop"\nat_s = 1\nvolts = 1e9\n', "volts"),
    ('[[fault]]\nkind = "rail_droop"\nat_s = 1\nvolts = 3.3\nrail = "v3v3"\n', "below"),
    ('[[fault]]\nkind = "rail_droop"\nat_s = 1\nrail = "v12"\n', "rail"),
    ('[[fault]]\nkind = "gyro_bias_step"\nat_s = 1\naxis = "w"\ndps = 1\n', "axis"),
    ('[[fault]]\nkind = "gyro_bias_step"\nat_s = 1\naxis = "x"\ndps = 0\n', "no fault"),
    ('[[fault]]\nkind = "gps_jam"\nat_s = 1\nduration_s = 2\nsatellites = 2.5\n', "whole"),
    ('[[fault]]\nkind = "gps_jam"\nat_s = 1\nduration_s = 2\nsatellites = -1\n', "satellites"),
    ('[[fault]]\nkind = "uart_bit_errors"\nat_s = 1\nduration_s = 2\nber = 0.9\n', "ber"),
    ('[[fault]]\nkind = "uart_byte_loss"\nat_s = 1\nduration_s = 2\nrate = 0.1\nuart = "uart9"\n', "uart"),
    ('[[fault]]\nkind = "sensor_stuck"\nat_s = 1\nduration_s = 2\npart = "flash"\n', "part"),
    ('[[fault]]\nkind = "spi_overclock"\nat_s = 1\nfactor = 0.5\n', "factor"),
    ('[[fault]]\nkind = "clock_drift"\nat_s = 1\nppm = 1e12\n', "ppm"),
    ('[[fault]]\nkind = "gps_delay"\nat_s = 1\nduration_s = 1e300\ndelay_s = 1\n', "duration_s"),
    ('fault = 3\n', "[[fault]]"),
    ('[[faultz]]\nkind = "brownout"\nat_s = 1\n', "top-level"),
    ('[[fault]]\nkind = [1]\nat_s = 1\n', "unknown"),
    ('not toml [', "not TOML"),
]


@pytest.mark.parametrize("text,needle", BAD)
def test_bad_fault_files(tmp_path, text, needle):
    with pytest.raises(FaultFileError) as exc:
        _load(tmp_path, text)
    msg = str(exc.value)
    assert needle in msg and "\n" not in msg and msg.startswith("fault file")


def test_non_utf8_and_missing_file(tmp_path):
    f = tmp_path / "latin1.toml"
    f.write_bytes(b'[[fault]]\nkind = "brownout"\nat_s = 1 # \xe9t\xe9\n')
    with pytest.raises(FaultFileError, match="not UTF-8"):
        load_faults(str(f))
    with pytest.raises(FaultFileError, match="cannot read"):
        load_faults(str(tmp_path / "nope.toml"))


SCHEDULE_BAD = [
    ('[[fault]]\nkind = "spi_dead"\nat_s = 1\nduration_s = 5\npart = "accel"\n'
     '[[fault]]\nkind = "spi_dead"\nat_s = 4\nduration_s = 5\npart = "accel"\n', "overlap"),
    ('[[fault]]\nkind = "clock_drift"\nat_s = 1\nppm = 5\n'
     '[[fault]]\nkind = "clock_drift"\nat_s = 50\nppm = 8\n', "overlap"),
    ('[[fault]]\nkind = "brownout"\nat_s = 3\n[[fault]]\nkind = "brownout"\nat_s = 3\n', "overlap"),
    ('[[fault]]\nkind = "brownout"\nat_s = 100\n', "scenario's end"),
    ('[[fault]]\nkind = "gps_outage"\nat_s = 90\nduration_s = 20\n', "beyond the scenario's end"),
]


@pytest.mark.parametrize("text,needle", SCHEDULE_BAD)
def test_bad_schedules(tmp_path, text, needle):
    _load(tmp_path, text)                         # each entry alone is fine
    with pytest.raises(FaultFileError, match=needle):
        _load(tmp_path, text, end_s=100.0)


def test_same_kind_on_different_parts_or_after_each_other_is_fine(tmp_path):
    fs = _load(tmp_path, '[[fault]]\nkind = "spi_dead"\nat_s = 1\nduration_s = 5\npart = "accel"\n'
                         '[[fault]]\nkind = "spi_dead"\nat_s = 2\nduration_s = 5\npart = "gyro_x"\n'
                         '[[fault]]\nkind = "spi_dead"\nat_s = 6\nduration_s = 1\npart = "accel"\n'
                         '[[fault]]\nkind = "gyro_bias_step"\nat_s = 6\naxis = "x"\ndps = 1\n'
                         '[[fault]]\nkind = "gyro_bias_step"\nat_s = 7\naxis = "x"\ndps = -1\n')
    check_schedule(fs, 100.0)


_value = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**12, 10**12),
                   st.booleans(), st.text(max_size=5), st.sampled_from(["x", "gps", "v5", "accel"]))


@settings(max_examples=200, deadline=None)
@given(kind=st.sampled_from(sorted(KINDS) + ["nope"]), at=_value,
       params=st.dictionaries(st.sampled_from(sorted({p for k in KINDS.values() for p in k.params})
                                              + ["zzz"]), _value, max_size=4))
def test_any_entry_is_accepted_or_a_one_line_error(kind, at, params):
    from emulator.faults import check_fault
    entry = {"kind": kind, "at_s": at, **params}
    try:
        f = check_fault(entry, "entry 1", 1)
    except FaultFileError as exc:
        assert "\n" not in str(exc)
        return
    assert math.isfinite(f.at_s) and f.at_s >= 0
    for v in f.params.values():
        assert isinstance(v, str) or (math.isfinite(v) and not isinstance(v, bool))
    if f.duration_s is not None:
        assert 0 < f.duration_s <= 1e6


@given(st.text(max_size=200))
def test_parser_never_crashes(tmp_path_factory, text):
    f = tmp_path_factory.mktemp("ff") / "f.toml"
    f.write_text(text, encoding="utf-8")
    try:
        load_faults(str(f), 600.0)
    except FaultFileError as exc:
        assert "\n" not in str(exc)
