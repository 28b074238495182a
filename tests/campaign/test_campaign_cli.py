"""``insboard campaign`` CLI: bad input is one line and exit 2 at once; --dry-run."""

from __future__ import annotations

import shlex

import pytest

from insboard.cli import main


def _write(tmp_path, text, name="c.toml"):
    p = tmp_path / name
    p.write_text(text)
    return str(p)


GOOD = ('name = "x"\nscenarios = ["drive"]\ngrades = ["thesis"]\ngps_presets = ["thesis"]\n'
        'seeds = [3, 4]\nduration_s = 20\n')


@pytest.mark.parametrize("text", [
    "name = ",                                              # not TOML
    GOOD.replace('seeds = [3, 4]', 'seeds = [3, 3]'),
    GOOD.replace('["drive"]', '["nosuch"]'),
    GOOD + 'colour = "red"\n',
    GOOD + 'fault_files = ["missing.toml"]\n',
])
def test_bad_campaign_file_is_one_line_exit_2(tmp_path, capsys, text):
    assert main(["campaign", _write(tmp_path, text), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("insboard campaign: error:") and "\n" not in err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("argv", [
    ["--workers", "0"], ["--workers", "x"], ["--scheduler", "localhost:8786"],
    ["--workers", "2", "--scheduler", "tcp://127.0.0.1:8786"], ["--retries", "-1"],
    ["--timeout", "0"],
])
def test_bad_options_exit_2(tmp_path, capsys, argv):
    with pytest.raises(SystemExit) as e:
        main(["campaign", _write(tmp_path, GOOD), *argv])
    assert e.value.code == 2
    assert "error:" in capsys.readouterr().err


def test_missing_file_exit_2(tmp_path, capsys):
    assert main(["campaign", str(tmp_path / "none.toml")]) == 2
    assert "no such campaign file" in capsys.readouterr().err


def test_dry_run_prints_each_runs_standalone_command(tmp_path, capsys):
    assert main(["campaign", _write(tmp_path, GOOD), "--dry-run", "--out", str(tmp_path / "o")]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert [ln.split("\t")[0] for ln in lines] == ["c000-s3", "c000-s4"]
    argv = shlex.split(lines[0].split("\t")[1])
    assert argv[:2] == ["insboard", "rehearse"]
    assert argv[argv.index("--seed") + 1] == "3" and argv[argv.index("--duration") + 1] == "20.0"
    # the recorded command is one rehearse accepts as is
    from insboard.campaign.capabilities import check_rehearse_args

    assert check_rehearse_args(argv[2:]) is None
