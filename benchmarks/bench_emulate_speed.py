"""End-to-end speed of a full default ``insboard emulate``, A/B against a reference checkout.

Times ``insboard emulate --speed max --link file:OUT --truth TRUTH.csv`` (default drive scenario,
600 s, thesis grade and GPS, truth written) of this tree and, with ``--reference DIR``, of another
checkout (e.g. ``git worktree add /tmp/ref 637d5fe``), alternating reference / this tree
``--repeats`` times, each launch a fresh process of this interpreter with ``PYTHONPATH`` set to
the tree. Per launch: wall time (launch to exit) and the child's CPU time (user + sys from
``os.wait4``: on a shared machine the less noisy figure). Prints every launch, the medians and
the ratios this / reference, and whether the two trees wrote the same link and truth bytes
(``cmp``: same seed -> same bytes).

    python benchmarks/bench_emulate_speed.py [--reference DIR ...] [--repeats 3] [--duration S]

``--reference`` may be given more than once (e.g. the issue's commit and main): all trees are
launched in turn, and each is compared with this tree.

Quote ``uptime``'s load (printed before and after) with the figures: the machine is shared.
"""

from __future__ import annotations

import argparse
import compileall
import filecmp
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("emulator", "firmware", "protocol_spec", "insboard", "host")
OUTPUTS = ("link.bin", "truth.csv", "truth_gps.csv")


def _load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def compile_tree(tree: Path) -> None:
    """Byte-compile a tree once, as an installed copy would be (this environment may set
    PYTHONDONTWRITEBYTECODE, which would make every launch compile every module again)."""
    for pkg in PACKAGES:
        if (tree / pkg).is_dir():
            compileall.compile_dir(str(tree / pkg), quiet=2)


def emulate(tree: Path, out: Path, duration_s: float | None, extra: list[str]) -> tuple[float, float]:
    """(wall s, CPU s) of one ``insboard emulate`` of ``tree`` writing into ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    argv = ["insboard", "emulate", "--speed", "max", "--link", f"file:{out / 'link.bin'}",
            "--truth", str(out / "truth.csv")] + extra
    if duration_s is not None:
        argv += ["--duration", f"{duration_s:g}"]
    code = ("import sys; from insboard.cli import main; sys.argv = " + repr(argv)
            + "; sys.exit(main())")
    env = dict(os.environ, PYTHONPATH=str(tree))
    t0 = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-c", code], env=env, cwd=str(out),
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _pid, status, ru = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    err = proc.stderr.read().decode(errors="replace") if proc.stderr else ""
    rc = os.waitstatus_to_exitcode(status)
    if rc != 0:
        raise SystemExit(f"emulate of {tree} failed (exit {rc}): {err.strip()[-300:]}")
    return wall, ru.ru_utime + ru.ru_stime


def same_outputs(a: Path, b: Path) -> dict[str, bool]:
    return {name: filecmp.cmp(a / name, b / name, shallow=False) for name in OUTPUTS
            if (a / name).exists() or (b / name).exists()}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--reference", type=Path, action="append", default=[],
                    help="a checkout to compare with (alternating; may be repeated)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--duration", type=float, default=None, help="virtual s (default: the scenario's 600 s)")
    ap.add_argument("--extra", default="", help="more emulate options, e.g. '--seed 2'")
    args = ap.parse_args()
    trees: dict[str, Path] = {}
    for ref in args.reference:
        if not (ref / "insboard" / "cli.py").is_file():
            print(f"--reference {ref}: not an insboard checkout", file=sys.stderr)
            return 2
        trees[f"ref{len(trees) + 1}"] = ref.resolve()
    trees["this"] = ROOT
    for tree in trees.values():
        compile_tree(tree)
    virtual_s = args.duration or 600.0
    print(f"load before: {_load()}")
    res: dict[str, list[tuple[float, float]]] = {k: [] for k in trees}
    with tempfile.TemporaryDirectory(prefix="bench_emulate_") as tmp:
        for i in range(args.repeats):
            for name, tree in trees.items():
                wall, cpu = emulate(tree, Path(tmp) / name, args.duration, args.extra.split())
                res[name].append((wall, cpu))
                print(f"run {i + 1} {name:>5}: wall {wall:6.2f} s ({virtual_s / wall:5.1f}x), "
                      f"CPU {cpu:6.2f} s ({virtual_s / cpu:5.1f}x)", flush=True)
        same = {k: same_outputs(Path(tmp) / k, Path(tmp) / "this") for k in trees if k != "this"}
    print(f"load after: {_load()}")
    med = {k: (statistics.median(w for w, _ in v), statistics.median(c for _, c in v))
           for k, v in res.items()}
    for k, (w, c) in med.items():
        print(f"median {k:>5}: wall {w:.2f} s = {virtual_s / w:.1f}x real time, CPU {c:.2f} s = "
              f"{virtual_s / c:.1f}x per CPU second  ({trees[k]})")
    tw, tc = med["this"]
    for k in trees:
        if k == "this":
            continue
        rw, rc = med[k]
        print(f"this / {k}: wall {tw / rw:.3f}, CPU {tc / rc:.3f}  "
              f"(speed-up {rw / tw:.2f}x wall, {rc / tc:.2f}x CPU); same bytes as {k}: "
              + ", ".join(f"{n} {v}" for n, v in same[k].items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
