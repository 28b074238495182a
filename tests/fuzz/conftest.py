"""Fixtures for the fuzzer's tests: a small synthetic clean stream (fast, made with the codec's
Encoder) and, for end-to-end runs, the real recorded one (made once per session)."""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
from fuzz_synth import clean_stream  # noqa: E402

HOSTS = Path(__file__).parent / "hosts"
@pytest.fixture
def clean():
    return clean_stream()


@pytest.fixture(scope="session")
def recorded_clean_dir(tmp_path_factory) -> Path:
    """A directory holding the cached real clean stream (1 s), recorded once."""
    from insboard.fuzz.stream import cached_clean
    d = tmp_path_factory.mktemp("clean")
    cached_clean(d, 1.0)
    return d


@pytest.fixture
def fuzz_out(tmp_path, recorded_clean_dir) -> Path:
    """An --out directory with the clean stream already cached."""
    out = tmp_path / "fuzz"
    out.mkdir()
    for f in recorded_clean_dir.glob("clean-*.bin"):
        shutil.copy(f, out / f.name)
    return out


def host_cmd(name: str) -> str:
    """The shell command running one of the planted-bug host programs on {port}."""
    return f"{sys.executable} {HOSTS / (name + '.py')} {{port}}"
