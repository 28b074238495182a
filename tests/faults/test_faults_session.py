"""The whole board + firmware with faults (insboard.session): each hardware fault seen on the
wire as the firmware reports it, and the fault log as its proof (applied, evidence)."""

import json

import pytest

from emulator.faults import fault_log_path
from insboard.session import Session, SessionConfig, SessionError
from protocol_spec.codec import Decoder, Frame

FAULTS = """
[[fault]]
kind = "sensor_stuck"
at_s = 1.0
part = "gyro_y"
duration_s = 1.0

[[fault]]
kind = "spi_dead"
at_s = 2.5
part = "accel"
duration_s = 1.0

[[fault]]
kind = "link_drop"
at_s = 4.0
duration_s = 0.5

[[fault]]
kind = "brownout"
at_s = 5.0

[[fault]]
kind = "gps_glitch"
at_s = 7.0
duration_s = 1.0
jump_m = 10

[[fault]]
kind = "pitot_block"
at_s = 60.0
duration_s = 1.0
"""


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    d = tmp_path_factory.mktemp("faultrun")
    (d / "f.toml").write_text(FAULTS)
    s = Session(SessionConfig(scenario="static", gps_preset="none", duration_s=6.5, speed="max",
                              link=f"file:{d / 'out.bin'}", truth=str(d / "truth.csv"),
                              faults=str(d / "f.toml")))
    s.run()
    s.close()
    frames = [f for f in Decoder().feed((d / "out.bin").read_bytes()) if isinstance(f, Frame)]
    log = [json.loads(x) for x in fault_log_path(d / "truth.csv").read_text().splitlines()]
    return frames, log


def test_stuck_gyro_register_on_the_wire(run):
    frames, log = run
    imu = [(f.t_us, f.fields["gyro_y_raw"], f.fields["gyro_x_raw"]) for f in frames if f.name == "imu_raw"]
    during = {g for t, g, _ in imu if 1_020_000 < t < 1_990_000}
    before = {g for t, g, _ in imu if t < 990_000 and t > 300_000}
    assert len(during) == 1 and len(before) > 1          # frozen, where noise moved it before
    assert len({x for t, _g, x in imu if 1_020_000 < t < 1_990_000}) > 1    # gyro_x still alive
    rec = log[0]
    assert rec["kind"] == "sensor_stuck" and rec["applied"] and "gyro_y register frozen" in rec["evidence"]


def test_dead_accel_counted_by_the_firmware(run):
    frames, log = run
    st = [(f.t_us, f.fields["spi_faults"] + f.fields["spi_empty_reads"]) for f in frames if f.name == "status"]
    before = [n for t, n in st if t < 2_400_000]
    during = [n for t, n in st if 2_600_000 < t < 3_500_000]
    assert during and before and max(during) > max(before)
    assert log[1]["applied"] and "read 0xFF" in log[1]["evidence"]


def test_link_drop_and_brownout_reboot(run):
    frames, log = run
    hellos = [f for f in frames if f.name == "hello"]
    assert hellos[-1].fields["reset_cause"] == 3 and 5_000_000 <= hellos[-1].t_us < 5_200_000
    assert hellos[-1].seq == 0
    ts = [f.t_us for f in frames]
    assert not [t for t in ts if 4_020_000 < t < 4_480_000]     # nothing arrived while down
    assert log[2]["applied"] and log[3]["applied"]


def test_unapplied_faults_say_so(run):
    _frames, log = run
    by = {r["kind"]: r for r in log}
    assert not by["gps_glitch"]["applied"] and "before the fault began" in by["gps_glitch"]["evidence"]
    assert not by["pitot_block"]["applied"]


def test_beyond_the_scenario_is_refused_at_once(tmp_path):
    f = tmp_path / "f.toml"
    f.write_text('[[fault]]\nkind = "brownout"\nat_s = 1e6\n')
    with pytest.raises(SessionError, match="scenario's end"):
        Session(SessionConfig(scenario="static", gps_preset="none", link=f"file:{tmp_path / 'o'}",
                              faults=str(f)))
