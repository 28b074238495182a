"""World + sensors cost, on the streaming trajectory a run uses: CPU time per 4 s truth block
(and per emulated second), truth_at near the present, and SensorSuite.sense() at 200 Hz (the
board's IMU + ADC cycles) plus truth_at at 100 Hz (GPS/truth writer), for the `thesis` and
`perfect` grades. CPU time (``time.process_time``), so a loaded machine inflates it less."""

from __future__ import annotations

import time

import numpy as np

from emulator.sensors.suite import SensorSuite
from emulator.world.scenario import load_scenario
from emulator.world.trajectory import stream_trajectory


def main() -> None:
    scn = load_scenario("drive")
    tr = stream_trajectory(scn)
    t0 = time.process_time()
    for _ in tr.iter_blocks():
        pass
    cpu = time.process_time() - t0
    print(f"drive truth: {scn.duration_s:.0f} s at {tr.rate_hz:.0f} Hz in {tr.n_blocks} blocks of "
          f"{tr.block_rows / tr.rate_hz:g} s: {cpu / tr.n_blocks * 1e3:.2f} ms CPU per block = "
          f"{cpu / scn.duration_s * 1e3:.3f} ms per emulated s")

    tr = stream_trajectory(scn)
    ts = np.sort(np.random.default_rng(0).uniform(0, tr.duration_s, 50_000))
    t0 = time.process_time()
    for t in ts:
        tr.truth_at(float(t))
    print(f"truth_at (ascending times, blocks made on the way): "
          f"{(time.process_time() - t0) / ts.size * 1e6:.2f} us CPU per call")

    for grade in ("thesis", "perfect"):
        tr = stream_trajectory(scn)
        suite = SensorSuite(tr, grade, 1)
        n_s = 300
        t0 = time.process_time()
        for k in range(n_s * 200):
            t = k / 200.0
            suite.sense(t)
            if k % 2 == 0:
                tr.truth_at(t)
        cpu = time.process_time() - t0
        print(f"{grade:>8}: sense() at 200 Hz + truth_at at 100 Hz, truth made on the way: "
              f"{cpu / n_s * 1e3:.2f} ms CPU per emulated s ({n_s / cpu:.0f} emulated s per CPU s)")


if __name__ == "__main__":
    main()
