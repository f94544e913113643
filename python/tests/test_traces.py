"""Traces: simulation, arrays, files, schemas, and their errors."""

from __future__ import annotations

import numpy as np
import pytest

import lfo


def test_simulate_gives_arrays_of_the_schema():
    t = lfo.simulate(map="office", strategy="rnd_zigzag", steps=1500, seed=3)
    assert len(t) == 1500
    assert t.perceptions.shape == (1500, 4) and t.perceptions.dtype == np.int64
    assert t.actions.shape == (1500,) and t.positions.shape == (1500, 2)
    assert t.schema == lfo.Schema.sensor("bits4")
    assert t.schema.features[0] == ("up", ["0", "1"])
    assert t.strategy == "rnd_zigzag" and t.map == "office"
    # The perception codes are the schema's mixed-radix code of the feature values.
    codes = [t.schema.encode(list(map(int, row))) for row in t.perceptions]
    assert codes == t.perception_codes.tolist()
    assert (t.perceptions[:, 0] * 8 + t.perceptions[:, 1] * 4 + t.perceptions[:, 2] * 2 + t.perceptions[:, 3] == t.perception_codes).all()
    # The same seed gives the same trace; another seed another one.
    again = lfo.simulate(map="office", strategy="rnd_zigzag", steps=1500, seed=3)
    assert (again.actions == t.actions).all()
    assert not (lfo.simulate(map="office", strategy="rnd_zigzag", steps=1500, seed=4).actions == t.actions).all()


def test_the_agent_never_enters_an_obstacle_and_moves_by_the_rule():
    world = lfo.GridWorld("maze")
    t = lfo.simulate(map="maze", strategy="rnd_walk", steps=2000, seed=1)
    obstacles = world.obstacles
    pos = t.positions
    assert not obstacles[pos[:, 0], pos[:, 1]].any()
    for s in range(len(t) - 1):
        assert world.step(int(pos[s, 0]), int(pos[s, 1]), int(t.actions[s])) == tuple(pos[s + 1])
        assert world.perceive(int(pos[s, 0]), int(pos[s, 1])) == t.perception_codes[s]


def test_simulate_matches_the_cli(cli, tmp_path):
    path = tmp_path / "t.csv"
    cli("simulate", "--map", "museum", "--strategy", "crash", "--steps", "700", "--seed", "9", "--sensor", "range3", "--out", path)
    ours = lfo.simulate(map="museum", strategy="crash", steps=700, seed=9, sensor="range3")
    theirs = lfo.read_trace(path)
    assert theirs.schema == ours.schema
    assert (theirs.perceptions == ours.perceptions).all()
    assert (theirs.actions == ours.actions).all()
    assert (theirs.positions == ours.positions).all()
    # And the package writes the CLI's bytes.
    ours.write(tmp_path / "ours.csv")
    assert (tmp_path / "ours.csv").read_bytes() == path.read_bytes()


@pytest.mark.parametrize("ext", ["csv", "parquet"])
def test_files_round_trip(tmp_path, ext):
    traces = [lfo.simulate(map=m, strategy="spiral", steps=300, seed=i) for i, m in enumerate(["empty", "maze"])]
    path = tmp_path / f"t.{ext}"
    lfo.write_traces(path, traces)
    back = lfo.read_traces(path)
    assert len(back) == 2
    for a, b in zip(traces, back):
        assert (a.perceptions == b.perceptions).all() and (a.actions == b.actions).all()
        assert (a.positions == b.positions).all()
        assert b.strategy == "spiral"
    with pytest.raises(ValueError, match="episodes"):
        lfo.read_trace(path)


def test_schedules_label_every_step():
    t = lfo.simulate(map="office", schedule="spiral:100,rnd_crash:150", seed=2)
    assert len(t) == 250
    assert t.behaviour[:100] == ["spiral"] * 100 and t.behaviour[100:] == ["rnd_crash"] * 150


def test_traces_of_your_own_schema():
    schema = lfo.Schema("vacuum", [("bump", ["no", "yes"]), ("dirt", ["0", "1", "2"])], ["go", "turn"])
    assert schema.perception_count == 6
    assert schema.encode([1, 2]) == 5 and schema.decode(5) == [1, 2]
    rng = np.random.default_rng(0)
    p = rng.integers(0, [2, 3], size=(50, 2))
    a = rng.integers(0, 2, size=50)
    t = lfo.Trace.from_arrays(p, a.astype(np.int32), schema, strategy="mine")
    assert (t.perceptions == p).all() and (t.actions == a).all() and t.positions is None
    flat = lfo.Trace.from_arrays(t.perception_codes, a, schema)
    assert (flat.perceptions == p).all()
    with pytest.raises(ValueError, match=r"actions\[3\] = 7"):
        lfo.Trace.from_arrays(p, np.where(np.arange(50) == 3, 7, a), schema)
    with pytest.raises(ValueError, match=r"perceptions\[0\]: value code 3 of feature 'dirt'"):
        lfo.Trace.from_arrays(np.array([[0, 3]]), np.array([0]), schema)
    with pytest.raises(ValueError, match="1 columns, schema 'vacuum' has 2 features"):
        lfo.Trace.from_arrays(np.zeros((2, 1)), np.zeros(2), schema)
    with pytest.raises(ValueError, match="2 perceptions and 3 actions"):
        lfo.Trace.from_arrays(np.zeros((2, 2)), np.zeros(3), schema)
    with pytest.raises(ValueError, match="lists value '0' twice"):
        lfo.Schema("bad", [("a", ["0", "0"])], ["x"])
    assert lfo.Schema.from_toml(schema.to_toml()) == schema


def test_bad_files_name_the_file_and_line(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("up,down,left,right,action\n0,0,0,0,up\n0,0,0,0,jump\n")
    with pytest.raises(ValueError, match=r"bad\.csv:3"):
        lfo.read_traces(bad, schema=lfo.Schema.sensor("bits4"))
    with pytest.raises(OSError, match="missing.csv"):
        lfo.read_traces(tmp_path / "missing.csv")
    with pytest.raises(ValueError, match="expected .csv or .parquet"):
        lfo.simulate(steps=5).write(tmp_path / "t.txt")
    with pytest.raises(ValueError, match="no map 'atlantis'"):
        lfo.simulate(map="atlantis")
    with pytest.raises(ValueError, match="strategy"):
        lfo.simulate(strategy="teleport")
    with pytest.raises(ValueError, match="at least 1"):
        lfo.simulate(steps=0)


def test_monte_carlo_distance_is_equation_10():
    t = lfo.simulate(strategy="walk", steps=10, seed=0)
    # A trace against itself: each pair o_i counted #o_i times among m = 10, |X x Y| = 80.
    codes = t.perception_codes * 5 + t.actions
    counts = {c: int((codes == c).sum()) for c in codes.tolist()}
    expected = -np.mean([np.log((counts[c] + 1) / (10 + 80)) for c in codes.tolist()])
    assert lfo.mc_distance(t, t) == pytest.approx(expected, rel=1e-12)


def test_the_continuous_world_matches_the_cli(cli, tmp_path):
    path = tmp_path / "c.csv"
    cli("simulate", "--world", "continuous", "--map", "office", "--strategy", "wall_follow", "--steps", "400", "--seed", "2", "--out", path)
    ours = lfo.simulate(world="continuous", map="office", strategy="wall_follow", steps=400, seed=2)
    theirs = lfo.read_trace(path)
    assert ours.positions is None and ours.poses.shape == (400, 3)
    assert theirs.schema == ours.schema
    assert (theirs.perceptions == ours.perceptions).all() and (theirs.actions == ours.actions).all()
    assert np.allclose(theirs.poses, ours.poses)
    ours.write(tmp_path / "ours.csv")
    assert (tmp_path / "ours.csv").read_bytes() == path.read_bytes()
    with pytest.raises(ValueError, match="world 'moon'"):
        lfo.simulate(world="moon")
    with pytest.raises(ValueError, match="schedule is the grid world's"):
        lfo.simulate(world="continuous", schedule="spiral:10")
