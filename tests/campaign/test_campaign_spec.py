"""Campaign files: parsing, validation (one-line errors naming the key) and the grid."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from insboard.campaign import grid
from insboard.campaign.spec import CampaignError, load_campaign, parse_campaign

NO_CHECKS: dict = {}
BASE = {"name": "t", "scenarios": ["drive"], "grades": ["thesis"], "gps_presets": ["thesis"],
        "runs": 3}


def parse(**over):
    d = {**BASE, **over}
    for k in [k for k, v in d.items() if v is None]:
        del d[k]
    return parse_campaign(d, checks=NO_CHECKS)


def test_minimal_file_gives_seeds_1_to_n_and_defaults():
    c = parse()
    assert c.seeds == (1, 2, 3)
    assert c.fault_files == (None,) and c.host_cmds == (None,) and c.duration_s is None
    rs = grid.runs(c)
    assert [r.run_id for r in rs] == ["c000-s1", "c000-s2", "c000-s3"]


def test_grid_is_the_product_of_the_axes_in_file_order():
    c = parse(scenarios=["drive", "flight"], grades=["thesis", "tactical", "perfect"],
              seeds=[7, 3], runs=None, duration_s=30)
    cells = grid.cells(c)
    assert len(cells) == 6 and len(grid.runs(c)) == 12
    assert (cells[0].scenario, cells[0].grade) == ("drive", "thesis")
    assert (cells[1].scenario, cells[1].grade) == ("drive", "tactical")
    assert (cells[3].scenario, cells[3].grade) == ("flight", "thesis")
    assert [r.seed for r in grid.runs(c)[:2]] == [7, 3]


def test_rehearse_args_carry_every_option(tmp_path):
    faults = tmp_path / "f.toml"
    faults.write_text('[[fault]]\nkind = "gps_outage"\nat_s = 5\n')
    c = parse_campaign({**BASE, "fault_files": ["none", "f.toml"], "host_cmds": ["builtin", "./h {port}"],
                        "duration_s": 12.5, "rehearse_args": ["--no-baro"]},
                       base_dir=tmp_path, checks=NO_CHECKS)
    assert c.fault_files == (None, str(faults.resolve()))
    assert c.host_cmds == (None, "./h {port}")
    r = [r for r in grid.runs(c) if r.cell.fault_file and r.cell.host_cmd][0]
    a = grid.rehearse_args(r, Path("/o"))
    assert a[a.index("--seed") + 1] == str(r.seed)
    assert a[a.index("--duration") + 1] == "12.5"
    assert a[a.index("--faults") + 1] == str(faults.resolve())
    assert a[a.index("--host-cmd") + 1] == "./h {port}"
    assert "--no-baro" in a and a[a.index("--out") + 1] == "/o"
    plain = grid.rehearse_args(grid.runs(c)[0], Path("/o"))
    assert "--faults" not in plain and "--host-cmd" not in plain
    assert grid.standalone_command(r, Path("/o")).startswith("insboard rehearse --scenario drive")
    assert "'./h {port}'" in grid.standalone_command(r, Path("/o"))


@pytest.mark.parametrize("over, words", [
    ({"name": ""}, "'name'"),
    ({"name": None}, "'name'"),
    ({"scenarios": []}, "'scenarios'"),
    ({"grades": None}, "missing key 'grades'"),
    ({"gps_presets": ["thesis", "thesis"]}, "twice"),
    ({"scenarios": [3]}, "'scenarios'"),
    ({"runs": 0}, "'runs'"),
    ({"runs": True}, "'runs'"),
    ({"runs": None}, "exactly one of 'seeds'"),
    ({"seeds": [1, 2]}, "exactly one of 'seeds'"),
    ({"runs": None, "seeds": [1, 1]}, "twice"),
    ({"runs": None, "seeds": [-1]}, "'seeds'"),
    ({"runs": None, "seeds": [1.5]}, "'seeds'"),
    ({"duration_s": 0}, "'duration_s'"),
    ({"duration_s": math.inf}, "'duration_s'"),
    ({"duration_s": "10"}, "'duration_s'"),
    ({"fault_files": ["nosuch.toml"]}, "no such file"),
    ({"fault_files": ["~nosuchuser0/f.toml"]}, "no such file"),
    ({"host_cmds": [""]}, "'host_cmds'"),
    ({"seed": [1]}, "unknown key 'seed'"),
    ({"rehearse_args": ["--seed", "3"]}, "set by the campaign"),
    ({"rehearse_args": ["--no-such-option"]}, "'rehearse_args'"),
    ({"rehearse_args": "--no-baro"}, "'rehearse_args'"),
])
def test_bad_tables_are_one_line_errors_naming_the_key(over, words):
    with pytest.raises(CampaignError) as e:
        parse(**over)
    msg = str(e.value)
    assert words in msg and "\n" not in msg


def test_unknown_names_are_refused_by_the_emulators_own_loaders():
    with pytest.raises(CampaignError, match="'scenarios': 'nosuch'"):
        parse_campaign({**BASE, "scenarios": ["drive", "nosuch"]})
    with pytest.raises(CampaignError, match="'grades': 'nosuch'"):
        parse_campaign({**BASE, "grades": ["nosuch"]})
    with pytest.raises(CampaignError, match="'gps_presets': 'nosuch'"):
        parse_campaign({**BASE, "gps_presets": ["nosuch"]})
    assert parse_campaign(BASE).scenarios == ("drive",)


def test_load_campaign_file_errors(tmp_path):
    with pytest.raises(CampaignError, match="no such campaign file"):
        load_campaign(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("name = \n")
    with pytest.raises(CampaignError, match="not valid TOML"):
        load_campaign(bad)
    with pytest.raises(CampaignError, match="is a directory"):
        load_campaign(tmp_path)
    bad.write_bytes(b"\xff\xfe")
    with pytest.raises(CampaignError):
        load_campaign(bad)


def test_scenario_file_beside_the_campaign_is_made_absolute(tmp_path):
    (tmp_path / "my.toml").write_text("x = 1\n")
    c = parse_campaign({**BASE, "scenarios": ["my.toml", "drive"]}, base_dir=tmp_path,
                       checks=NO_CHECKS)
    assert c.scenarios == (str((tmp_path / "my.toml").resolve()), "drive")


def test_unsupported_axes_are_refused_until_rehearse_takes_them(monkeypatch, tmp_path):
    from insboard.campaign import capabilities

    (tmp_path / "f.toml").write_text("")
    c = parse_campaign({**BASE, "fault_files": ["f.toml"], "host_cmds": ["h"]}, base_dir=tmp_path,
                       checks=NO_CHECKS)
    monkeypatch.setattr(capabilities, "has_option", lambda o: False)
    with pytest.raises(CampaignError, match="no --faults option"):
        grid.check_supported(c)
    monkeypatch.setattr(capabilities, "has_option", lambda o: o == "--faults")
    with pytest.raises(CampaignError, match="no --host-cmd option"):
        grid.check_supported(c)
    monkeypatch.setattr(capabilities, "has_option", lambda o: True)
    grid.check_supported(c)
    grid.check_supported(parse())   # no faults, built-in host: always fine


names = st.lists(st.text("abcdefgh_-", min_size=1, max_size=6), min_size=1, max_size=3,
                 unique=True)


@given(scen=names, grades=names, gps=names, hosts=st.none() | names,
       seeds=st.lists(st.integers(0, 2**40), min_size=1, max_size=5, unique=True),
       dur=st.none() | st.floats(0.01, 1e5))
def test_property_valid_tables_expand_to_the_full_grid(scen, grades, gps, hosts, seeds, dur):
    d = {"name": "p", "scenarios": scen, "grades": grades, "gps_presets": gps, "seeds": seeds}
    if hosts is not None:
        d["host_cmds"] = hosts
    if dur is not None:
        d["duration_s"] = dur
    c = parse_campaign(d, checks=NO_CHECKS)
    rs = grid.runs(c)
    assert len(rs) == len(scen) * len(grades) * len(gps) * len(hosts or [None]) * len(seeds)
    assert len({r.run_id for r in rs}) == len(rs)
    for r in rs:
        a = grid.rehearse_args(r, Path("/o"))
        assert a[a.index("--seed") + 1] == str(r.seed)
        assert ("--duration" in a) == (dur is not None)


toml_values = st.recursive(
    st.none() | st.booleans() | st.integers(-5, 5) | st.floats(allow_nan=True) | st.text(max_size=5),
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=4), inner,
                                                                 max_size=3), max_leaves=6)


@given(key=st.sampled_from(["name", "scenarios", "grades", "gps_presets", "fault_files",
                            "host_cmds", "seeds", "runs", "duration_s", "rehearse_args", "other"]),
       value=toml_values)
def test_property_any_value_is_accepted_or_a_campaign_error(key, value):
    d = dict(BASE)
    d[key] = value
    try:
        c = parse_campaign(d, checks=NO_CHECKS)
    except CampaignError as exc:
        assert "\n" not in str(exc)
    else:
        assert len(grid.runs(c)) >= 1


def test_capabilities_are_read_from_rehearses_own_parser():
    from insboard.campaign.capabilities import check_rehearse_args, has_option

    assert has_option("--seed") and has_option("--no-baro") and not has_option("--no-such")
    assert check_rehearse_args(["--no-baro"]) is None
    assert "--speed" in (check_rehearse_args(["--speed", "fast"]) or "")
