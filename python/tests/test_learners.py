"""Learners and models: every learner by name, the numbers against the CLI's, files, merging,
errors, and the GIL."""

from __future__ import annotations

import json
import pickle
import threading
import time

import numpy as np
import pytest

import lfo
import lfo.learners


def training(strategy: str, seed: int = 1, steps: int = 600) -> list[lfo.Trace]:
    return [lfo.simulate(map=m, strategy=strategy, steps=steps, seed=seed + i) for i, m in enumerate(lfo.names("maps"))]


@pytest.fixture(scope="module")
def crash():
    return training("rnd_crash")


@pytest.fixture(scope="module")
def test_trace():
    return lfo.simulate(map="office", strategy="rnd_crash", steps=500, seed=99)


def test_every_registered_learner_is_a_class_and_a_name(crash, test_trace):
    names = lfo.learner_names()
    assert {"pfa", "transducer", "ctx", "smm", "iohmm", "knn", "dt", "nb", "pnn", "rprop"} <= set(names)
    for name in names:
        cls = getattr(lfo.learners, "".join(p.capitalize() for p in name.split("_")))
        est = cls(memory=2) if name != "rprop" else cls(memory=2, iterations=20)
        assert isinstance(est, lfo.Learner) and est.name == name
        model = est.fit(crash)
        assert model.kind == name and model.label == "rnd_crash" and model.memory == "model2"
        proba = model.predict_proba(test_trace)
        assert proba.shape == (len(test_trace), 5)
        assert np.allclose(proba.sum(axis=1), 1.0) and (proba >= 0).all()
        assert (model.predict(test_trace) == proba.argmax(axis=1)).all()
        if model.scores_traces:
            steps = model.step_log_probs(test_trace)
            assert model.score(test_trace) == pytest.approx(steps.sum(), rel=1e-9)
            assert model.distance(test_trace) == pytest.approx(-steps.sum() / len(test_trace), rel=1e-9)
        else:
            with pytest.raises(TypeError, match="gives no probability to whole traces"):
                model.score(test_trace)


def test_the_transducer_predicts_what_it_scores(crash, test_trace):
    model = lfo.learner("transducer", memory=(2, 1)).fit(crash)
    proba = model.predict_proba(test_trace)
    chosen = proba[np.arange(len(test_trace)), test_trace.actions]
    assert np.allclose(np.log(chosen), model.step_log_probs(test_trace), rtol=1e-12)


def test_settings_are_checked_by_name(crash):
    assert lfo.learner("knn", k=5).get_params()["k"] == 5
    assert lfo.learner("knn").get_params()["k"] == 3
    assert lfo.learner("iohmm", states=4).get_params()["states"] == 4
    assert lfo.learner("pfa", reading="argmax").get_params()["reading"] == "argmax"
    with pytest.raises(ValueError, match="k must be at least 1"):
        lfo.learner("knn", k=0)
    with pytest.raises(ValueError, match="unknown field `kk`"):
        lfo.learner("knn", kk=3)
    with pytest.raises(ValueError, match="learner 'svm': expected one of"):
        lfo.learner("svm")
    with pytest.raises(ValueError, match="memory model '9,9,9'"):
        lfo.learner("pfa", memory="9,9,9")
    with pytest.raises(TypeError, match="memory"):
        lfo.learner("pfa", memory=1.5)
    with pytest.raises(ValueError, match="no common strategy label"):
        lfo.learner("pfa").fit(crash + training("walk", steps=50))
    with pytest.raises(ValueError, match="no observations"):
        lfo.learner("transducer").fit([], label="x")


def test_models_train_and_recognise_as_the_cli_does(cli, tmp_path, crash):
    walk = training("rnd_walk", seed=7)
    lfo.write_traces(tmp_path / "crash.csv", crash)
    lfo.write_traces(tmp_path / "walk.parquet", walk)
    probe = lfo.simulate(map="maze", strategy="rnd_walk", steps=400, seed=5)
    probe.write(tmp_path / "probe.csv")
    for name, extra in [("transducer", []), ("pfa", []), ("ctx", []), ("knn", ["--param", "k=5"])]:
        cli("train", "--learner", name, "--memory", "2", *extra, "--out", tmp_path / f"{name}_crash.json", tmp_path / "crash.csv")
        params = {"k": 5} if name == "knn" else {}
        ours = lfo.learner(name, memory=2, **params).fit(crash)
        assert ours.to_json() == (tmp_path / f"{name}_crash.json").read_bytes(), name
        acc = json.loads(cli("evaluate", "accuracy", "--model", tmp_path / f"{name}_crash.json", "--seed", "4", "--json", tmp_path / "probe.csv"))
        mine = ours.accuracy(probe, seed=4)
        assert mine["accuracy"] == acc["accuracy"] and mine["expected_accuracy"] == acc["expected_accuracy"]
    cli("train", "--learner", "transducer", "--memory", "2", "--out", tmp_path / "walk.json", tmp_path / "walk.parquet")
    models = [lfo.load_model(tmp_path / "transducer_crash.json"), lfo.load_model(tmp_path / "walk.json")]
    theirs = json.loads(cli("recognize", "--model", tmp_path / "transducer_crash.json", "--model", tmp_path / "walk.json", "--online", "--json", tmp_path / "probe.csv"))
    ours = lfo.recognize(models, probe, online=True)
    assert ours == theirs
    assert ours["answer"] == "rnd_walk"
    switching = lfo.simulate(map="office", schedule="rnd_walk:300,rnd_crash:300", seed=3)
    switching.write(tmp_path / "switching.csv")
    theirs = json.loads(cli("segment", "--model", tmp_path / "transducer_crash.json", "--model", tmp_path / "walk.json", "--json", tmp_path / "switching.csv"))
    ours = lfo.segment(models, switching)
    assert ours == theirs
    assert ours["frame_accuracy"] > 0.8
    learned = lfo.segment(models, switching, switch="learn")
    assert 0 < learned["switch"] < 0.5
    theirs = json.loads(cli("segment", "--model", tmp_path / "transducer_crash.json", "--model", tmp_path / "walk.json", "--min-length", "250", "--json", tmp_path / "switching.csv"))
    bounded = lfo.segment(models, switching, min_length=250)
    assert bounded == theirs
    assert all(s["end"] - s["start"] >= 250 for s in bounded["segments"][:-1])
    # ctx adapts to the trace it scores: its rounds of adaptation, as the CLI runs them.
    ctx = [lfo.learner("ctx", memory=3).fit(training(s, steps=300)) for s in ("rnd_walk", "rnd_crash")]
    for i, m in enumerate(ctx):
        m.save(tmp_path / f"ctx{i}.json")
    for rounds in (0, 10):
        theirs = json.loads(cli("segment", "--model", tmp_path / "ctx0.json", "--model", tmp_path / "ctx1.json", "--rounds", str(rounds), "--json", tmp_path / "switching.csv"))
        assert lfo.segment(ctx, switching, rounds=rounds) == theirs


def test_recognition_and_segmentation_refuse_bad_candidates(crash, test_trace):
    t = lfo.learner("transducer").fit(crash)
    with pytest.raises(ValueError, match=r"models\[0\] and models\[1\] are both labelled 'rnd_crash'"):
        lfo.recognize([t, lfo.learner("pfa").fit(crash)], test_trace)
    with pytest.raises(ValueError, match="gives no probability to whole traces"):
        lfo.recognize([lfo.learner("knn").fit(crash, label="k")], test_trace)
    ring8 = lfo.simulate(strategy="rnd_walk", sensor="ring8", steps=100)
    with pytest.raises(ValueError, match="cannot read this trace"):
        lfo.recognize([t], ring8)
    with pytest.raises(ValueError, match="no candidate"):
        lfo.recognize([], test_trace)
    with pytest.raises(ValueError, match="switch"):
        lfo.segment([t], test_trace, switch=2.0)
    with pytest.raises(ValueError, match="min_length"):
        lfo.segment([t], test_trace, min_length=0)


def test_files_and_pickles_round_trip(tmp_path, crash, test_trace):
    for name in ["pfa", "transducer", "ctx", "smm", "dt"]:
        m = lfo.learner(name).fit(crash)
        m.save(tmp_path / "m.json")
        back = lfo.load_model(tmp_path / "m.json")
        assert back == m and back.to_json() == m.to_json()
        assert pickle.loads(pickle.dumps(m)) == m
        assert np.array_equal(back.predict_proba(test_trace), m.predict_proba(test_trace))
    with pytest.raises(ValueError, match="<model>"):
        lfo.Model.from_json(b'{"format": "lfo-model", "version": 1, "kind": "pfa"')


def test_shards_merge_to_the_model_of_their_union(crash):
    for name in ["pfa", "transducer"]:
        whole = lfo.learner(name, memory=3).fit(crash)
        est = lfo.learner(name, memory=3)
        for shard in (crash[:2], crash[2:3], crash[3:]):
            model = est.partial_fit(shard)
        assert model.to_json() == whole.to_json()
        assert est.model_ == whole
        halves = lfo.learner(name, memory=3).fit(crash[:3]).merge(lfo.learner(name, memory=3).fit(crash[3:]))
        assert halves == whole
    ctx = lfo.learner("ctx").fit(crash)
    assert not ctx.is_mergeable
    with pytest.raises(ValueError, match="do not merge"):
        ctx.merge(ctx)
    with pytest.raises(ValueError, match="cannot merge"):
        lfo.learner("pfa").fit(crash).merge(lfo.learner("pfa").fit(crash, label="other"))


def test_agents_act_and_follow(crash):
    model = lfo.learner("transducer").fit(crash)
    trace = lfo.simulate(map="maze", strategy="rnd_crash", steps=200, seed=3)
    agent = model.agent(seed=1)
    proba = model.predict_proba(trace)
    for t, (x, y) in enumerate(zip(trace.perception_codes, trace.actions)):
        assert np.allclose(agent.action_probs(int(x)), proba[t])
        agent.observe(int(x), int(y))
    assert 0 <= model.sample_action(trace, seed=2) < 5
    # The true strategy as an agent replays lfo.simulate's run.
    oracle = lfo.strategy("rnd_crash", seed=3)
    oracle.reset(3)
    world = lfo.GridWorld("maze")
    pos = world.start
    for x, y in zip(trace.perception_codes, trace.actions):
        assert world.perceive(*pos) == x
        assert oracle.act(int(x)) == y
        pos = world.step(*pos, int(y))
    with pytest.raises(ValueError, match="perception code 16"):
        agent.act(16)
    clone = model.run(map="office", steps=300, seed=4)
    assert len(clone) == 300 and clone.positions is not None
    assert lfo.mc_distance(clone, crash[2]) > 0


def test_long_calls_release_the_gil(crash):
    model = lfo.learner("transducer", memory=3).fit(crash)
    # A call long enough that the main thread gets scheduled beside the pool's threads, which
    # keep every core busy: 150 copies of the traces took 1 ms on a 2-core machine, too short
    # for the main thread to run at all, GIL or not.
    traces = crash * 150
    for _ in range(12):
        began = time.perf_counter()
        model.score_many(traces)
        if time.perf_counter() - began >= 0.05:
            break
        traces = traces * 2
    window = {}

    def work():
        window["start"] = time.perf_counter()
        model.score_many(traces)
        window["end"] = time.perf_counter()

    worker = threading.Thread(target=work)
    stamps = []
    worker.start()
    while worker.is_alive():
        stamps.append(time.perf_counter())
    worker.join()
    inside = [s for s in stamps if window["start"] < s < window["end"]]
    # The main thread ran Python while the call was in Rust: it cannot with the GIL held.
    assert len(inside) > 10, (len(inside), window["end"] - window["start"])


def test_a_panic_becomes_a_runtime_error():
    with pytest.raises(RuntimeError, match="internal error in lfo"):
        lfo._native._panic_for_tests()
