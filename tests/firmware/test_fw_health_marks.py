"""The firmware marks what it knows is wrong in ``imu_raw.invalid`` and reports a 5 V rail
excursion at once (issue 13 item 4)."""

from __future__ import annotations

from emulator.board import Board, BoardConfig
from firmware.app import FirmwareImage
from firmware.wire import IMU_INVALID
from protocol_spec.codec import Decoder, Frame

from tests.firmware.test_fw_board import booted, frames


def test_dead_gyro_and_accelerometer_are_marked(board):
    import numpy as np
    board.accel.accel_b_mps2 = np.array([0.3, -0.2, -9.8])   # at rest: not a stuck (0, 0, 0)
    booted(board)
    board.run_until(300_000_000)
    board.slots[0] = None                  # gyro_x and the accelerometer stop driving MISO
    board.slots[3] = None
    board.run_until(400_000_000)
    imu = [f for f in frames(board.host_received()) if f.name == "imu_raw"]
    good = [f for f in imu if f.t_us < 290_000]
    bad = [f for f in imu if f.t_us > 320_000]
    assert good and all(f.fields["invalid"] == 0 for f in good)
    want = IMU_INVALID["gyro_x"] | IMU_INVALID["accel"]
    assert bad and all(f.fields["invalid"] & want == want for f in bad)
    assert all(f.fields["invalid"] & (IMU_INVALID["gyro_y"]) == 0 for f in bad)


def test_rail_droop_marks_samples_and_sends_a_status_at_once():
    b = Board(BoardConfig(seed=4))
    b.power_on(FirmwareImage())
    b.sched.run_until(1_500_000_000)
    b.uart1.drain_tx(b.sched.now_ns)
    b.rails.droop_v["v5"] = 0.25
    b.sched.run_until(1_550_000_000)
    fr = [e for e in Decoder().feed(b.uart1.drain_tx(b.sched.now_ns)) if isinstance(e, Frame)]
    status = [f for f in fr if f.name == "status"]
    assert status and status[0].t_us < 1_525_000                 # within ~2 ADC cycles
    assert 4650 < status[0].fields["rail_5v_mv"] < 4850
    rail = IMU_INVALID["rail_5v"]
    assert any(f.fields["invalid"] & rail for f in fr if f.name == "imu_raw")
    b.rails.droop_v["v5"] = 0.0
    b.sched.run_until(1_600_000_000)
    fr = [e for e in Decoder(track_seq=False).feed(b.uart1.drain_tx(b.sched.now_ns)) if isinstance(e, Frame)]
    assert [f for f in fr if f.name == "status"]                   # back in tolerance: reported
    assert fr[-1].name != "imu_raw" or fr[-1].fields["invalid"] & rail == 0
