"""A Gymnasium environment of the Roomba grid world, policies from models and strategies, and
recording traces from any Gymnasium environment with discrete observations.

- :class:`RoombaEnv` (registered as ``lfo/Roomba-v0``): the thesis's world. The move rule and the
  sensor are the library's (:class:`lfo.GridWorld`); the observation is one value code per
  feature of the sensor's schema (``MultiDiscrete``; for ``bits4`` the obstacle bits
  ``up, down, left, right``), the action one of the schema's five (``Discrete(5)``: up, down,
  left, right, stand). The reward is 1 for each cell cleaned (entered for the first time in the
  episode), the coverage a vacuum is for; an episode is truncated after ``max_steps`` steps and
  never terminates otherwise.
- :func:`policy`: a trained :class:`lfo.Model` or a built-in strategy as a policy for any env of
  its schema.
- :func:`record`: episodes of any env with ``Discrete``/``MultiDiscrete`` observations and a
  ``Discrete`` action space as :class:`lfo.Trace` objects, ready to ``fit``.
"""

from __future__ import annotations

from typing import Any, Callable

import gymnasium
import numpy as np
from gymnasium import spaces

from . import Agent, GridWorld, Model, Schema, Trace

__all__ = ["RoombaEnv", "Policy", "policy", "record"]

ENV_ID = "lfo/Roomba-v0"

# Colours of the rgb_array render (RGB 0-255).
_FREE = (245, 245, 240)
_OBSTACLE = (60, 60, 70)
_CLEANED = (170, 205, 235)
_AGENT = (215, 50, 40)


class RoombaEnv(gymnasium.Env):
    """The Roomba grid world as a Gymnasium environment.

    ``RoombaEnv(map="office", sensor="bits4", max_steps=1500, random_start=False)``: ``map`` a
    built-in name (``lfo.names("maps")``) or a map file; ``sensor`` one of ``bits4``, ``ring8``,
    ``range3``. ``reset(seed=...)`` starts on the map's start cell, or with ``random_start`` on a
    cell drawn (with the seed) among those reachable from it. ``info`` carries ``position``
    (row, col), ``perception`` (the schema's code) and ``cleaned`` (cells so far).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        map: str = "office",
        sensor: str = "bits4",
        max_steps: int = 1500,
        random_start: bool = False,
        render_mode: str | None = None,
        cell_pixels: int = 8,
    ) -> None:
        if max_steps < 1:
            raise ValueError(f"max_steps {max_steps}: expected at least 1")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode {render_mode!r}: expected None or 'rgb_array'")
        self.world = GridWorld(map, sensor)
        self.schema: Schema = self.world.schema
        self.max_steps = max_steps
        self.random_start = random_start
        self.render_mode = render_mode
        self.cell_pixels = cell_pixels
        radices = [len(values) for _, values in self.schema.features]
        self.observation_space = spaces.MultiDiscrete(np.array(radices, dtype=np.int64), dtype=np.int64)
        self.action_space = spaces.Discrete(len(self.schema.actions))
        self._obstacles = self.world.obstacles
        self._reachable = self.world.reachable_cells()
        self._pos = self.world.start
        self._steps = 0
        self._cleaned = np.zeros_like(self._obstacles)

    def _observation(self) -> np.ndarray:
        code = self.world.perceive(*self._pos)
        return np.array(self.schema.decode(code), dtype=np.int64)

    def _info(self) -> dict[str, Any]:
        return {
            "position": self._pos,
            "perception": self.world.perceive(*self._pos),
            "cleaned": int(self._cleaned.sum()),
        }

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        if self.random_start:
            row, col = self._reachable[self.np_random.integers(len(self._reachable))]
            self._pos = (int(row), int(col))
        else:
            self._pos = self.world.start
        self._steps = 0
        self._cleaned = np.zeros_like(self._obstacles)
        self._cleaned[self._pos] = True
        return self._observation(), self._info()

    def step(self, action):
        if not self.action_space.contains(action):
            raise ValueError(f"action {action!r}: expected an action of {self.action_space}")
        self._pos = self.world.step(*self._pos, int(action))
        reward = 0.0 if self._cleaned[self._pos] else 1.0
        self._cleaned[self._pos] = True
        self._steps += 1
        truncated = self._steps >= self.max_steps
        return self._observation(), reward, False, truncated, self._info()

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        image = np.empty(self._obstacles.shape + (3,), dtype=np.uint8)
        image[:] = _FREE
        image[self._cleaned] = _CLEANED
        image[self._obstacles] = _OBSTACLE
        image[self._pos] = _AGENT
        k = self.cell_pixels
        return np.repeat(np.repeat(image, k, axis=0), k, axis=1)


gymnasium.register(id=ENV_ID, entry_point="lfo.gym:RoombaEnv")


class Policy:
    """An :class:`lfo.Agent` as a policy: ``policy(observation) -> action``, the observation one
    value code per feature of the agent's schema (a ``Discrete`` observation is one feature).
    The agent's state moves on with every call; :meth:`reset` starts a new episode, the n-th
    (from 0) with seed ``seed + n``, so that the first episode is ``lfo.simulate``'s run of the
    same seed."""

    def __init__(self, agent: Agent, seed: int = 0) -> None:
        self.agent = agent
        self.schema = agent.schema
        self.seed = seed
        self._resets = 0

    def reset(self) -> None:
        self.agent.reset(self.seed + self._resets)
        self._resets += 1

    def __call__(self, observation: Any) -> int:
        values = np.atleast_1d(np.asarray(observation, dtype=np.int64)).tolist()
        return int(self.agent.act(self.schema.encode(values)))


def policy(behaviour: Model | str, seed: int = 0) -> Policy:
    """A policy for an env of the behaviour's schema: a trained :class:`lfo.Model` (its clone) or
    the name of a built-in strategy (which acts on ``bits4``)."""
    agent = Agent.strategy(behaviour, seed) if isinstance(behaviour, str) else behaviour.agent(seed)
    return Policy(agent, seed)


def _schema_of(env: gymnasium.Env) -> Schema:
    """The env's schema: its own (``RoombaEnv``), else one made from its spaces: features ``o0``,
    ``o1``, ... with values ``0 .. n-1``, actions ``a0 .. a{n-1}``."""
    inner = env.unwrapped
    if isinstance(getattr(inner, "schema", None), Schema):
        return inner.schema
    obs, act = env.observation_space, env.action_space
    if isinstance(obs, spaces.Discrete):
        radices = [int(obs.n)]
    elif isinstance(obs, spaces.MultiDiscrete) and obs.nvec.ndim == 1:
        radices = [int(n) for n in obs.nvec]
    else:
        raise TypeError(f"record: observation space {obs} is not Discrete or a flat MultiDiscrete")
    if not isinstance(act, spaces.Discrete):
        raise TypeError(f"record: action space {act} is not Discrete")
    features = [(f"o{i}", [str(v) for v in range(n)]) for i, n in enumerate(radices)]
    return Schema(type(inner).__name__, features, [f"a{a}" for a in range(int(act.n))])


def record(
    env: gymnasium.Env,
    policy: Callable[[Any], Any],
    episodes: int = 1,
    seed: int = 0,
    max_steps: int | None = None,
    label: str | None = None,
) -> list[Trace]:
    """Runs ``policy`` in ``env`` for ``episodes`` episodes (reset with seeds ``seed``,
    ``seed + 1``, ...) and returns one :class:`lfo.Trace` per episode: at each step the
    observation before the action, and the action. Positions are kept when ``info`` has a
    ``position`` (``RoombaEnv``'s). An episode ends when the env terminates or truncates, or after
    ``max_steps`` steps. ``label`` names the behaviour (default: the policy's agent's name)."""
    schema = _schema_of(env)
    offset = np.asarray(getattr(env.observation_space, "start", 0), dtype=np.int64)
    if label is None:
        agent = getattr(policy, "agent", None)
        label = agent.name if agent is not None else "policy"
    traces = []
    for e in range(episodes):
        if hasattr(policy, "reset"):
            policy.reset()
        observation, info = env.reset(seed=seed + e)
        perceptions, actions, positions = [], [], []
        steps = 0
        while max_steps is None or steps < max_steps:
            action = policy(observation)
            perceptions.append(np.atleast_1d(np.asarray(observation, dtype=np.int64) - offset))
            actions.append(int(action))
            if "position" in info:
                positions.append(info["position"])
            observation, _, terminated, truncated, info = env.step(action)
            steps += 1
            if terminated or truncated:
                break
        traces.append(
            Trace.from_arrays(
                np.array(perceptions, dtype=np.int64).reshape(len(actions), -1),
                np.array(actions, dtype=np.int64),
                schema,
                positions=np.array(positions, dtype=np.int64) if len(positions) == len(actions) and positions else None,
                strategy=label,
                episode=str(e) if episodes > 1 else None,
            )
        )
    return traces
