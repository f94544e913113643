"""The Gymnasium environment, policies and recording."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import lfo
import lfo.gym


@pytest.mark.parametrize("sensor", ["bits4", "ring8", "range3"])
def test_the_env_passes_gymnasiums_checker(sensor):
    env = gymnasium.make("lfo/Roomba-v0", map="office", sensor=sensor, max_steps=200, random_start=True, render_mode="rgb_array").unwrapped
    check_env(env, skip_render_check=False)
    assert env.observation_space.nvec.tolist() == [len(v) for _, v in env.schema.features]


def test_the_env_is_registered_and_deterministic():
    env = gymnasium.make("lfo/Roomba-v0", map="maze", max_steps=50, random_start=True, render_mode="rgb_array")
    a, info_a = env.reset(seed=5)
    b, info_b = env.reset(seed=5)
    assert (a == b).all() and info_a == info_b
    frame = env.render()
    world = lfo.GridWorld("maze")
    assert frame.shape == (world.rows * 8, world.cols * 8, 3) and frame.dtype == np.uint8
    total, steps = 0.0, 0
    truncated = False
    while not truncated:
        _, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert not terminated
        total += reward
        steps += 1
    assert steps == 50 and total == info["cleaned"] - 1


def test_a_strategy_driving_the_env_is_lfo_simulate():
    env = lfo.gym.RoombaEnv(map="office", max_steps=1500)
    [trace] = lfo.gym.record(env, lfo.gym.policy("rnd_zigzag", seed=3))
    sim = lfo.simulate(map="office", strategy="rnd_zigzag", steps=1500, seed=3)
    assert trace.strategy == "rnd_zigzag" and trace.schema == sim.schema
    assert (trace.perceptions == sim.perceptions).all()
    assert (trace.actions == sim.actions).all()
    assert (trace.positions == sim.positions).all()


def test_a_clone_drives_the_env_and_its_demonstrations_train():
    demos = [lfo.simulate(map=m, strategy="rnd_walk", steps=500, seed=i) for i, m in enumerate(lfo.names("maps"))]
    model = lfo.learner("transducer", memory=1).fit(demos)
    env = lfo.gym.RoombaEnv(map="museum", max_steps=300)
    traces = lfo.gym.record(env, lfo.gym.policy(model, seed=1), episodes=3, seed=10)
    assert [len(t) for t in traces] == [300, 300, 300]
    assert [t.episode for t in traces] == ["0", "1", "2"]
    assert all(t.strategy == "rnd_walk" for t in traces)
    again = lfo.learner("transducer", memory=1).fit(traces)
    assert lfo.recognize([again], demos[0])["answer"] == "rnd_walk"


class Corridor(gymnasium.Env):
    """A toy env of a user's: position 0..4 on a line, observation the position, actions
    left/right."""

    observation_space = gymnasium.spaces.Discrete(5)
    action_space = gymnasium.spaces.Discrete(2)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.x = 0
        return self.x, {}

    def step(self, action):
        self.x = min(4, max(0, self.x + (1 if action == 1 else -1)))
        return self.x, 0.0, self.x == 4, False, {}


def test_any_discrete_env_records_traces():
    env = Corridor()
    rng = np.random.default_rng(0)
    traces = lfo.gym.record(env, lambda obs: int(rng.random() < 0.7), episodes=4, max_steps=100, label="drifter")
    assert traces[0].schema.features == [("o0", ["0", "1", "2", "3", "4"])]
    assert traces[0].schema.actions == ["a0", "a1"]
    assert all(t.positions is None for t in traces)
    model = lfo.learner("transducer", memory=1).fit(traces)
    assert model.label == "drifter"
    p = model.predict_proba(traces[0])
    assert p[:, 1].mean() == pytest.approx(0.7, abs=0.15)
    with pytest.raises(TypeError, match="not Discrete"):
        lfo.gym.record(gymnasium.make("CartPole-v1"), lambda o: 0)
