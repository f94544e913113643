"""`lfo.reproduce` is `lfo reproduce`: the same results.json, number for number."""

from __future__ import annotations

import json
import re

import pytest

import lfo


def small_config(cli, tmp_path):
    """The quick protocol without the studies beyond the thesis (a few seconds)."""
    text = cli("reproduce", "--quick", "--print-config")
    text = re.sub(r"(\[(?:beyond|continuous)\]\nenabled = )true", r"\1false", text)
    text = re.sub(r"sizes = \[[^\]]*\]", "sizes = [500]", text)
    path = tmp_path / "small.toml"
    path.write_text(text)
    return path


def test_reproduce_writes_what_the_cli_writes(cli, tmp_path):
    config = small_config(cli, tmp_path)
    cli("reproduce", "--config", config, "--seed", "3", "--quiet", "--out", tmp_path / "cli")
    results = lfo.reproduce(config=config, out=tmp_path / "py", seed=3)
    theirs = json.loads((tmp_path / "cli" / "results.json").read_text())
    assert results == theirs
    assert (tmp_path / "py" / "results.json").read_bytes() == (tmp_path / "cli" / "results.json").read_bytes()
    assert (tmp_path / "py" / "index.html").exists() and (tmp_path / "py" / "report.md").exists()
    timings = json.loads((tmp_path / "py" / "timings.json").read_text())
    assert [p for p, _ in timings["phases"]][-1] == "report"


def test_reproduce_refuses_a_bad_config(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[protocol]\nseed = -1\n")
    with pytest.raises(ValueError, match="bad.toml"):
        lfo.reproduce(config=bad, out=tmp_path / "out")


def test_continuous_runs_the_continuous_world_with_every_learner(cli, tmp_path):
    config = small_config(cli, tmp_path)
    cli("reproduce", "--config", config, "--continuous", "--quiet", "--out", tmp_path / "cli")
    results = lfo.reproduce(config=config, out=tmp_path / "py", continuous=True)
    assert results == json.loads((tmp_path / "cli" / "results.json").read_text())
    every = ["pfa", "dt", "pnn", "knn", "rprop", "nb", "transducer", "ctx", "smm", "iohmm"]
    assert results["config"]["continuous"]["enabled"] is True
    assert results["config"]["continuous"]["learners"] == every
    assert results["continuous"] is not None
