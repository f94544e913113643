"""lfo: learning from observation. Watch an agent act, tell which behaviour it follows
(behaviour recognition) and act like it (behaviour cloning).

The Python face of the ``lfo`` Rust library: every number comes from the same code as the ``lfo``
command line, with the same seeds giving the same results. See docs/python.md for a tour.

- Traces: :func:`simulate`, :func:`read_trace`, :func:`read_traces`, :meth:`Trace.from_arrays`,
  :meth:`Trace.write`, :func:`write_traces`; their :class:`Schema`.
- Learners: :func:`learner` (any learner of the registry by name), or the classes of
  :mod:`lfo.learners`; ``fit`` gives a :class:`Model`.
- Recognition and segmentation: :func:`recognize`, :func:`segment`.
- Agents and worlds: :class:`Agent`, :class:`GridWorld`, and :mod:`lfo.gym` (a Gymnasium
  environment, policies, recording).
- Scaling out: :meth:`Learner.partial_fit`, :meth:`Model.merge`, and :mod:`lfo.distributed` (Dask).
- The whole thesis protocol: :func:`reproduce`.
"""

from __future__ import annotations

import os
from typing import Any, Iterable, Sequence

from ._native import (
    Agent,
    GridWorld,
    Learner,
    Model,
    Schema,
    Trace,
    mc_distance,
    read_traces,
    simulate,
    version,
    write_traces,
)
from . import _native

__version__ = version()

__all__ = [
    "Agent",
    "GridWorld",
    "Learner",
    "Model",
    "Schema",
    "Trace",
    "learner",
    "learner_names",
    "load_model",
    "mc_distance",
    "names",
    "read_trace",
    "read_traces",
    "recognize",
    "reproduce",
    "segment",
    "simulate",
    "strategy",
    "write_traces",
]


def names(what: str) -> list[str]:
    """The names a registry knows: ``"learners"``, ``"sequence_learners"`` (those that score
    traces), ``"strategies"``, ``"maps"`` (built in) or ``"sensors"``."""
    return _native.names(what)


def learner_names() -> list[str]:
    """Every learner of the registry, by name (docs/learners.md)."""
    return _native.names("learners")


def learner(name: str, memory: Any = None, encoding: str = "onehot", seed: int = 0, **params: Any) -> Learner:
    """A learner by registry name with its settings, e.g. ``lfo.learner("knn", memory=2, k=5)``.

    ``memory`` is ``1``, ``2``, ``3`` (the thesis's models), ``"k,j"`` or a pair ``(k, j)``
    (``k`` perceptions, ``j`` actions; default Model 3); ``encoding`` (``"onehot"`` or
    ``"codes"``) is the classifiers' features; ``seed`` the seed of learners that draw random
    numbers. The other keywords are the learner's settings, as in the ``[cloning.learner.NAME]``
    table of ``lfo reproduce --print-config``.
    """
    return Learner(name, memory=memory, encoding=encoding, seed=seed, **params)


def load_model(path: str | os.PathLike[str]) -> Model:
    """Reads a model file (written by ``lfo train`` or :meth:`Model.save`)."""
    return Model.load(path)


def strategy(name: str, seed: int = 0) -> Agent:
    """A built-in strategy as an :class:`Agent` (``lfo.names("strategies")`` lists them)."""
    return Agent.strategy(name, seed)


def read_trace(path: str | os.PathLike[str], schema: Schema | None = None, features: Sequence[str] | None = None) -> Trace:
    """The one trace of a CSV or Parquet file (a file of several episodes: :func:`read_traces`)."""
    traces = read_traces(path, schema=schema, features=list(features) if features else None)
    if len(traces) != 1:
        raise ValueError(
            f"{os.fspath(path)}: {len(traces)} episodes; read_trace reads a file of one "
            "(use read_traces for several)"
        )
    return traces[0]


def recognize(
    models: Iterable[Model],
    trace: Trace,
    online: bool = False,
    threshold: float = 0.95,
    log_base: str = "e",
    divisor: str = "observations",
) -> dict[str, Any]:
    """Which model a trace is closest to (least distance ``-log P / m``): the object
    ``lfo recognize --json`` prints, as a dict: ``answer``, ``distances`` (label to distance),
    ``tied``, ``observations``, ``episode``, ``unseen_values``, and with ``online=True``
    ``online`` (``labels``, ``posterior`` after each step, ``settles_after``). ``unseen_values``
    counts a file's values that the schema does not list, so it is 0 for a trace in memory (a
    file read with a schema has already turned those values into the unknown perception,
    ``perception_count + 1`` in ``Trace.perception_codes``)."""
    return _native.recognize(list(models), trace, online, threshold, log_base, divisor)


def segment(
    models: Iterable[Model],
    trace: Trace,
    switch: float | str = 0.001,
    floor: float = 0.01,
    rounds: int = 10,
    min_length: int = 1,
) -> dict[str, Any]:
    """Which behaviour was active when: the object ``lfo segment --json`` prints, as a dict:
    ``segments`` (``start``, ``end`` exclusive, ``label``, ``confidence``), ``labels``,
    ``posterior`` (one row per step), ``switch``, and for a trace with a ``behaviour`` column
    ``truth``, ``frame_accuracy``, ``boundary_f1``. ``switch`` is the per-step switch probability,
    or ``"learn"`` to fit it. ``rounds``: the most passes in which a model that adapts to the trace
    (``ctx``) adapts only to the steps the last pass's posterior gives it (0: one pass).
    ``min_length``: the fewest steps a segment lasts (1: no minimum; the last may be cut short by
    the trace's end); the posterior stays the chain's without the minimum."""
    return _native.segment(list(models), trace, switch, floor, rounds, min_length)


def reproduce(
    config: str | os.PathLike[str] | None = None,
    out: str | os.PathLike[str] = "out",
    quick: bool = False,
    seed: int | None = None,
    strategies: str | None = None,
    continuous: bool = False,
) -> dict[str, Any]:
    """Runs every experiment of the thesis as ``lfo reproduce`` does, writes the report into
    ``out`` (index.html, report.md, results.json, tables, figures) and returns ``results.json``
    as a dict. ``config`` is a config file (``lfo reproduce --print-config`` writes the default).
    ``continuous``: the continuous world's study with every learner (``--continuous``)."""
    return _native.reproduce(config, out, quick, seed, strategies, continuous)
