"""``insboard scenarios [NAME|FILE]``: list the built-in scenarios, or show one."""

from __future__ import annotations

import argparse
import sys

HELP = "list the built-in scenarios (or show one)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario", nargs="?", metavar="NAME|FILE",
                        help="a built-in scenario name or a scenario TOML file to show")
    parser.add_argument("--build", action="store_true",
                        help="also build the truth trajectory and print its figures (distance, speeds)")


def _segment_text(seg) -> str:
    bits = []
    if seg.to_speed_mps is not None:
        bits.append(f"to {seg.to_speed_mps:g} m/s")
    if seg.kind in ("turn", "coordinated_turn"):
        bits.append(f"{seg.turn_deg:+g} deg" if seg.turn_rate_dps is None else f"{seg.turn_rate_dps:+g} deg/s")
    if seg.kind == "climb":
        bits.append(f"flight path {seg.climb_deg:+g} deg")
    for axis in ("roll", "pitch", "yaw"):
        v = getattr(seg, f"{axis}_deg")
        if v:
            bits.append(f"{axis} {v:+g} deg")
    if seg.ramp_s is not None:
        bits.append(f"ramp {seg.ramp_s:g} s")
    if not seg.gps:
        bits.append("NO GPS")
    return ", ".join(bits)


def _show(name: str, build: bool) -> int:
    from emulator.world.scenario import ScenarioError, load_scenario
    try:
        scn = load_scenario(name)
    except ScenarioError as exc:
        print(f"insboard scenarios: error: {exc}", file=sys.stderr)
        return 2
    st, env = scn.start, scn.environment
    print(f"{scn.name}: {scn.description}")
    print(f"  source    {scn.source}")
    print(f"  start     {st.lat_deg:.6f} N {st.lon_deg:.6f} E, {st.alt_m:g} m, heading {st.heading_deg:g} deg, "
          f"{st.start_utc.isoformat()}")
    print(f"  duration  {scn.duration_s:g} s in {len(scn.segments)} segments")
    print(f"  board     {env.board_temp_c:g} C" + (f" + {env.board_warmup_c:g} C (tau {env.board_warmup_tau_s:g} s)"
                                                   if env.board_warmup_c else "")
          + (" (profile)" if env.board_temp_profile else ""))
    print(f"  air       sea level {101325 + env.sea_level_pressure_offset_pa:.0f} Pa, "
          f"{15 + env.sea_level_temp_offset_c:g} C; wind {env.wind_speed_mps:g} m/s from {env.wind_from_deg:g} deg")
    print(f"  iron      hard {list(env.hard_iron_apm)} A/m, soft {[list(r) for r in env.soft_iron]}")
    t = 0.0
    print("  segments")
    for i, seg in enumerate(scn.segments):
        print(f"    {i:3d}  t={t:7.1f} s  {seg.kind:<16} {seg.duration_s:7.1f} s  {_segment_text(seg)}")
        t += seg.duration_s
    if build:
        import numpy as np

        from emulator.world.trajectory import stream_trajectory
        tr = stream_trajectory(scn)              # block by block: any length fits in memory
        dist = gps_off = 0.0
        v_max, alt_lo, alt_hi = 0.0, np.inf, -np.inf
        for b, blk in enumerate(tr.iter_blocks()):
            rows = blk if b == 0 else blk[1:]    # consecutive blocks share one row
            speed = np.linalg.norm(rows[:, 3:6], axis=1)
            dist += float(np.sum(speed)) / tr.rate_hz
            gps_off += float(np.sum(rows[:, 27] < 0.5)) / tr.rate_hz
            v_max = max(v_max, float(speed.max()))
            alt_lo, alt_hi = min(alt_lo, float(rows[:, 23].min())), max(alt_hi, float(rows[:, 23].max()))
        print(f"  built     {tr.source.n_rows} samples at {tr.rate_hz:g} Hz; distance {dist:.1f} m, "
              f"max speed {v_max:.2f} m/s, GPS hidden {gps_off:.1f} s, "
              f"altitude {alt_lo:.1f}..{alt_hi:.1f} m")
    return 0


def run(args) -> int:
    from emulator.world.scenario import ScenarioError, builtin_names, load_scenario
    if args.scenario:
        return _show(args.scenario, args.build)
    print("built-in scenarios (insboard scenarios NAME shows one):")
    for name in builtin_names():
        try:
            scn = load_scenario(name)
            print(f"  {name:<14} {scn.duration_s:7.1f} s  {scn.description}")
        except ScenarioError as exc:
            print(f"  {name:<14} INVALID: {exc}")
    return 0
