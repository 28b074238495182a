"""Issue 13, item 1: a property test drives every subcommand's parser with generated arguments
and files and asserts: exit status in {0, 1, 2}, no traceback on stderr, bounded time.

Runs in-process (``insboard.cli.main``) in a scratch folder. Arguments are drawn from each
subcommand's own options (read from its argparse parser, so new options are covered as they
appear) with values from a pool of hostile and ordinary ones: numbers (0, -1, NaN, inf, 1e-300,
1e400, huge integers), bytes-y text, paths to non-UTF-8 / non-TOML / empty / valid files,
folders, missing paths, paths under a file, JSON null/lists, recordings. Options that would
make a run long get bounded values only (``--duration`` ≤ 0.05 s or invalid, ``--speed`` max or
invalid, ``--timeout-s`` small), and links are files, so every example ends quickly; options
that run user commands (``*-cmd``) are left out. A SIGALRM watchdog turns a hang into a
failure. The catch-all in ``insboard.cli`` turns an unexpected exception into exit 70, which
this test reports as a failure (with the one line that names it).
"""

from __future__ import annotations

import argparse
import io
import json
import os
import shutil
import signal
import sys
import time
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

sys.path.insert(0, str(Path(__file__).parent))
from cli_procs import stream  # noqa: E402

from insboard import cli  # noqa: E402

CI = os.environ.get("HYPOTHESIS_PROFILE") == "ci"
# examples per subcommand: cheap ones many, ones that build a board or spawn an emulator few
BUDGET = {"scenarios": 40, "decode": 40, "replay": 25, "calibrate": 25, "doctor": 3,
          "host": 12, "trace": 10, "emulate": 10, "rehearse": 3, "campaign": 6}
DEFAULT_BUDGET = 6
WATCHDOG_S = 120            # far above any example's need: only a hang reaches it
SKIP_OPTIONS = ("cmd",)     # options that run a user's program
NUMBERS = ["0", "-1", "1", "3", "0.01", "nan", "inf", "-inf", "1e-300", "1e400", "1e6",
           "99999999999999999999999", "0x10", "", " ", "1,5", "true"]
BOUNDED = {"--duration": ["0.02", "0.05", "0", "-1", "nan", "inf", "x", "1e-300"],
           "--speed": ["max", "0", "nan", "inf", "1e-300", "-3", "warp"],
           "--timeout-s": ["0.2", "0.3", "-1", "nan", "x"],
           "--link": ["file:out.bin", "file:folder", "file:missing/x.bin", "file:", "udp:3",
                      "tcp:notaport", "tcp:99999", "pty:x", ""],
           "--gps-link": ["file:gps.bin", "file:folder", "bogus", ""],
           "--port": ["loop://", "/nonexistent/tty", "socket://127.0.0.1:1", "bin.toml",
                      "folder", "", "spy://", "\x00"],
           "--workers": ["1", "0", "-1", "x"]}
SAFE_DEFAULTS = {"emulate": ["--speed", "max", "--duration", "0.05", "--link", "file:out.bin"],
                 "trace": ["--duration", "0.02"],
                 "host": ["--port", "loop://", "--timeout-s", "0.2", "--duration", "0.05"],
                 "rehearse": ["--speed", "max", "--duration", "0.5", "--no-progress"]}


class Hung(BaseException):
    """The watchdog fired: a command did not end."""


def _pool_files(root: Path) -> list[str]:
    (root / "bin.toml").write_bytes(b"\xff\xfe\x00\x81[")
    (root / "bad.toml").write_text("a = = 1\n[[[")
    (root / "empty.toml").write_text("")
    (root / "types.toml").write_text('name = 3\nduration_s = "x"\n[[segment]]\nkind = 7\n')
    (root / "faults.toml").write_text('[[fault]]\nkind = "link_drop"\nat_s = nan\n')
    shutil.copy(Path(cli.__file__).parents[1] / "emulator" / "world" / "scenarios" /
                "obstacle.toml", root / "scenario.toml")
    (root / "null.json").write_text("null")
    (root / "list.json").write_text("[1, 2]")
    (root / "cal.json").write_text('{"gyro_offset_dps": [1, "x", 3]}')
    (root / "folder").mkdir()
    raw = stream(3.0)
    (root / "netlist.txt").write_text("spi2 Y0 gyro_x nopart 5.0 hct lcx\n")
    for name, meta in (("rec", {"options": {}}), ("rec_null", None),
                       ("rec_bad", {"options": {"navigator": [1], "calibration": {"a": 1}}}),
                       ("rec_nav", {"options": {"navigator": {"baro_rate_hz": 0,
                                                              "declination_deg": "x"}}})):
        d = root / name
        d.mkdir()
        (d / "raw.bin").write_bytes(raw[: len(raw) - 7])
        (d / "meta.json").write_text(json.dumps(meta))
    (root / "rec_dir" / "raw.bin").mkdir(parents=True)
    return ["bin.toml", "bad.toml", "empty.toml", "types.toml", "faults.toml", "scenario.toml",
            "null.json", "list.json", "cal.json", "netlist.txt", "folder", "rec", "rec_null",
            "rec_bad", "rec_nav",
            "rec_dir", "rec/raw.bin", "missing", "missing/deeper.x", "bin.toml/under",
            "-", "", "drive", "thesis", "none", "default"]


@pytest.fixture(scope="module")
def scratch(tmp_path_factory) -> tuple[Path, list[str]]:
    root = tmp_path_factory.mktemp("cliprop")
    return root, _pool_files(root)


def _subparser(name: str) -> argparse.ArgumentParser:
    parser = cli.build_parser(only=name)
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return sub.choices[name]


def _argv(name: str, paths: list[str]) -> st.SearchStrategy[list[str]]:
    p = _subparser(name)
    values = st.one_of(st.sampled_from(NUMBERS), st.sampled_from(paths),
                       st.text(max_size=6))
    options, positionals = [], []
    for a in p._actions:
        if isinstance(a, argparse._HelpAction):
            continue
        if not a.option_strings:
            pool = st.sampled_from(list(a.choices)) | values if a.choices else values
            positionals.append(pool)
            continue
        opt = a.option_strings[-1]
        if any(s in opt for s in SKIP_OPTIONS) or a.help == argparse.SUPPRESS:
            continue
        if a.nargs == 0:
            options.append(st.just([opt]))
        elif opt in BOUNDED:
            options.append(st.sampled_from(BOUNDED[opt]).map(lambda v, o=opt: [o, v]))
        else:
            pool = (st.sampled_from([str(c) for c in a.choices]) | values) if a.choices else values
            options.append(pool.map(lambda v, o=opt: [o, v]))
    pos = st.tuples(*positionals).map(list) if positionals else st.just([])
    # positionals sometimes left out or doubled (argparse's own errors are exercised too)
    pos = st.one_of(pos, pos.map(lambda v: v[:-1]), pos.map(lambda v: v + v[-1:]))
    opts = st.lists(st.sampled_from(options).flatmap(lambda s: s), max_size=4) if options \
        else st.just([])
    return st.tuples(opts, pos).map(lambda t: [x for pair in t[0] for x in pair] + t[1])


def _run(argv: list[str]) -> tuple[int, str, float]:
    def fire(_s, _f):
        raise Hung()

    old = signal.signal(signal.SIGALRM, fire)
    signal.alarm(WATCHDOG_S)
    out, err = io.StringIO(), io.StringIO()
    t0 = time.monotonic()
    try:
        with redirect_stdout(out), redirect_stderr(err):
            try:
                rc = cli.main(argv)
            except SystemExit as exc:
                rc = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
    except Hung:
        raise AssertionError(f"insboard {' '.join(map(repr, argv))} did not end in "
                             f"{WATCHDOG_S} s; stderr: {err.getvalue()[-500:]}") from None
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
    return rc, err.getvalue(), time.monotonic() - t0


@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.slow) if n == "rehearse" else n
                                  for n in cli.SUBCOMMANDS])
def test_every_subcommand_survives_generated_arguments(name: str, scratch, monkeypatch) -> None:
    root, paths = scratch
    monkeypatch.chdir(root)
    monkeypatch.delenv("INSBOARD_TRACEBACK", raising=False)
    budget = BUDGET.get(name, DEFAULT_BUDGET)
    budget = max(2, budget // 4) if CI else budget
    safe = SAFE_DEFAULTS.get(name, [])

    @settings(max_examples=budget, deadline=None, database=None,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much,
                                     HealthCheck.function_scoped_fixture])
    @given(args=_argv(name, paths))
    def check(args: list[str]) -> None:
        argv = [name, *safe, *args]
        rc, err, _wall = _run(argv)
        assert rc in (0, 1, 2), f"insboard {argv!r} -> exit {rc}: {err[-800:]}"
        assert "Traceback" not in err, f"insboard {argv!r}: {err[-2000:]}"

    check()


def test_a_path_with_a_nul_byte_is_a_one_line_error():
    from insboard.paths import PathError, check_input_file, check_output_dir, check_output_file

    for check in (check_output_dir, check_output_file, check_input_file):
        with pytest.raises(PathError, match="NUL byte"):
            check("a\x00b", "--record")
