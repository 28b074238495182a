"""One call from a user's ``--scenario NAME|FILE`` to a truth trajectory.

``load_trajectory("drive")`` (built-in name), ``load_trajectory("my.toml")`` (scenario file) or
``load_trajectory("track.csv")`` (trajectory replay, :mod:`emulator.world.replay`); each a
:class:`emulator.world.stream.StreamingTrajectory`, made in blocks as it is read. Errors are
``ValueError`` subclasses (ScenarioError / ReplayError) with a one-line message naming the file
and key, for the CLI to print.
"""

from __future__ import annotations

from pathlib import Path

from emulator.world.scenario import load_scenario
from emulator.world.stream import StreamingTrajectory

DEFAULT_SCENARIO = "drive"


def load_trajectory(name_or_path: str | Path = DEFAULT_SCENARIO) -> StreamingTrajectory:
    if str(name_or_path).lower().endswith(".csv"):
        from emulator.world.replay import trajectory_from_csv
        return trajectory_from_csv(name_or_path)
    from emulator.world.trajectory import stream_trajectory
    return stream_trajectory(load_scenario(name_or_path))
