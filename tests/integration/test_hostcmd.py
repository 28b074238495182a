"""insboard.hostcmd: placeholder filling (property-tested) and the grace → SIGTERM → SIGKILL stop."""

import shlex
import time

import pytest
from hypothesis import given, strategies as st

from insboard.hostcmd import HostCommand, HostCommandError, fill, placeholders


@given(st.text(min_size=1, max_size=40))
def test_fill_quotes_any_value_as_one_word(value):
    filled = fill("prog {port} --x", port=value)
    assert shlex.split(filled) == ["prog", value, "--x"]


def test_placeholders_and_literal_braces():
    assert placeholders("a {port} {{port}} {out}") == {"port", "out"}
    assert fill("echo {{}} {port}", port="/dev/pts/3") == "echo {} /dev/pts/3"


@pytest.mark.parametrize("template,err", [("", "empty"), ("x {nope}", "unknown placeholder {nope}"),
                                          ("x {gps_port}", "{gps_port}")])
def test_fill_errors(template, err):
    with pytest.raises(HostCommandError, match=err.replace("{", r"\{").replace("}", r"\}")):
        fill(template, port="p", out="o", gps_port=None)


def test_exit_status_and_stderr_tail(tmp_path):
    h = HostCommand("echo oops >&2; exit 3", stderr_path=tmp_path / "err")
    end = h.stop(5.0)
    assert (end.exit_status, end.how) == (3, "exited")
    assert "oops" in h.stderr_tail()
    assert "3" in end.describe()


def test_sigterm_then_sigkill(tmp_path):
    h = HostCommand("sleep 30", stderr_path=tmp_path / "err")
    assert h.stop(0.2).how == "sigterm"
    stubborn = HostCommand("trap '' TERM; sleep 30 & wait; sleep 30", stderr_path=tmp_path / "e2")
    t0 = time.monotonic()
    end = stubborn.stop(0.1)
    assert end.how == "sigkill" and end.exit_status < 0
    assert time.monotonic() - t0 < 10
