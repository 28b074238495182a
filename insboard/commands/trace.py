"""``insboard trace``: run the emulated board and write its SPI bus activity as a VCD file.

By default the board runs the real firmware (boot sequence, acquisition, flash); with
``--workload scripted`` it runs the scripted 100 Hz bare-hardware acquisition loop
(emulator/mcu/workload.py) instead, whose rate and SCLK can be set.
"""

from __future__ import annotations

import argparse
import json
import sys

HELP = "record the SPI bus transactions of an emulated run and export them as VCD"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--duration", type=float, default=1.0, metavar="S",
                        help="virtual seconds to run (default 1)")
    parser.add_argument("--out", default="trace.vcd", metavar="PATH", help="VCD output file")
    parser.add_argument("--scenario", default=None, metavar="NAME|FILE",
                        help="drive the sensors from a scenario (default: scripted, at rest)")
    parser.add_argument("--grade", default="thesis", help="sensor grade with --scenario")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--netlist", default=None, metavar="NAME|FILE",
                        help="netlist variant (default, no_hct, no_lcx) or a netlist file")
    parser.add_argument("--workload", choices=("firmware", "scripted"), default="firmware",
                        help="what drives the bus: the board firmware (default) or the scripted "
                             "bare-hardware loop (--rate, --sclk)")
    parser.add_argument("--rate", type=float, default=100.0, metavar="HZ",
                        help="acquisition rate of the scripted workload (default 100)")
    parser.add_argument("--sclk", type=int, default=1_000_000, metavar="HZ",
                        help="SPI2 SCLK the scripted workload asks for (default 1 MHz)")
    parser.add_argument("--json", default=None, metavar="PATH",
                        help="also write the transactions as JSON lines")


def _fail(msg: str) -> int:
    print(f"insboard trace: error: {msg}", file=sys.stderr)
    return 2


def run(args: argparse.Namespace) -> int:
    from emulator.board import Board, BoardConfig
    from emulator.clock import NS_PER_S
    from emulator.mcu.workload import AcquisitionWorkload
    from emulator.netlist import NetlistError, load

    if not (args.duration > 0) or args.duration > 3600:
        return _fail("--duration must be in (0, 3600] seconds")
    from insboard.paths import PathError, check_output_file
    try:
        for what, path in (("--out", args.out), ("--json", args.json)):
            if path:
                check_output_file(path, what)
    except PathError as exc:
        return _fail(str(exc))
    if not (0 < args.rate <= 2000):
        return _fail("--rate must be in (0, 2000] Hz")
    if args.sclk < 60_000:
        return _fail("--sclk must be at least 60 kHz")
    try:
        netlist = load(args.netlist)
    except (NetlistError, OSError) as exc:
        return _fail(str(exc))
    sensors = None
    if args.scenario:
        try:
            from emulator.sensors.suite import SensorSuite
            from emulator.world.loader import load_trajectory

            sensors = SensorSuite(load_trajectory(args.scenario), args.grade, args.seed)
        except (ValueError, OSError, ImportError) as exc:
            return _fail(f"scenario {args.scenario!r}: {exc}")
    try:
        board = Board(BoardConfig(seed=args.seed, netlist=netlist, sensors=sensors,
                                  waveforms=True, trace_transactions=1_000_000))
    except ValueError as exc:           # e.g. a netlist part with no model
        return _fail(f"--netlist {args.netlist}: {exc}" if args.netlist else str(exc))
    if args.workload == "firmware":
        from firmware.app import FirmwareImage

        boot = FirmwareImage()
        running = "trace: running the board firmware"
    else:
        boot = AcquisitionWorkload(args.rate, sclk_hz=args.sclk).boot
        running = ("trace: running the scripted bare-hardware acquisition workload "
                   f"({args.rate:g} Hz: 3 gyro words, accelerometer burst, pressure read, 4 ADC)")
    from insboard.stopping import stop_on_signals

    try:
        end_ns = int(args.duration * NS_PER_S)
        t_ns = 0
        with stop_on_signals() as stop:     # Ctrl-C / SIGTERM: end at a 10 ms boundary
            print(running, file=sys.stderr, flush=True)
            board.power_on(boot)
            while t_ns < end_ns and not stop:  # drain the UARTs as a link would (TX never fills)
                t_ns = min(t_ns + NS_PER_S // 100, end_ns)
                board.sched.run_until(t_ns)
                board.uart1.drain_tx(t_ns)
                board.uart_gps_out.drain_tx(t_ns)
        if stop:
            print(f"trace: stopped by signal {stop.signum} at t = {t_ns / NS_PER_S:.3f} s; "
                  "writing what was traced", file=sys.stderr)
        changes = board.write_vcd(args.out)
    except ValueError as exc:
        return _fail(str(exc))
    except OSError as exc:
        return _fail(f"cannot write {args.out}: {exc}")
    if args.json:
        try:
            with open(args.json, "w", encoding="utf-8") as fh:
                for txn in board.recorder.transactions:
                    fh.write(json.dumps(txn.as_dict()) + "\n")
        except OSError as exc:
            return _fail(f"cannot write {args.json}: {exc}")
    c = board.counters()
    faults = {k: v for k, v in c.items()
              if k.startswith("spi") and not k.endswith(("transactions", "transfers", "bytes"))
              and v}
    print(f"trace: {c['trace.transactions']} transactions, {changes} value changes -> {args.out}")
    print("trace: faults: " + (", ".join(f"{k}={v}" for k, v in faults.items()) or "none"))
    return stop.exit_status
