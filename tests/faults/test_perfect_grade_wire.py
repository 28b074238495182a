"""``--grade perfect`` gives the truth on the wire (issue 12 fidelity fix): no rail tolerance or
noise, so the 5 V rail's 37 deg/s/V effect on the ADIS16100 zero point is gone as well."""

from emulator.analog.rails import NOMINAL_V, Rails
from emulator.sensors.grade import load_grade
from insboard.session import Session, SessionConfig
from protocol_spec.codec import Decoder, Frame


def test_only_the_perfect_grade_is_error_free():
    assert load_grade("perfect").error_free
    assert not load_grade("thesis").error_free and not load_grade("tactical").error_free


def test_ideal_rails_are_nominal():
    r = Rails(3, noise=False, tolerance=False)
    assert [r.v5(0.1), r.v3v3(0.1), r.v9(0.1)] == [NOMINAL_V["v5"], NOMINAL_V["v3v3"], NOMINAL_V["v9"]]


def test_perfect_grade_gyros_read_zero_at_rest(tmp_path):
    for seed in (1, 2, 3):
        out = tmp_path / f"p{seed}.bin"
        s = Session(SessionConfig(scenario="static", grade="perfect", gps_preset="none", seed=seed,
                                  duration_s=1.5, speed="max", link=f"file:{out}"))
        s.run()
        s.close()
        imu = [f for f in Decoder().feed(out.read_bytes()) if isinstance(f, Frame) and f.name == "imu_raw"]
        assert len(imu) > 50
        words = {(f.fields["gyro_x_raw"], f.fields["gyro_y_raw"], f.fields["gyro_z_raw"]) for f in imu[5:]}
        assert words == {(0, 0, 0)}, (seed, words)
