"""Training and scoring over many trace files on a Dask cluster (``dask.distributed``).

A count-based model (pfa, transducer) is the sum of its shards' counts: each worker fits the
traces of its files, the fitted models are merged pairwise in a tree on the cluster, and the
result is byte for byte the model one process trained on every file (:meth:`lfo.Model.merge`).
Models travel between processes as their model files (pickling a :class:`lfo.Model` writes its
JSON). The same code runs on a laptop's ``LocalCluster`` and on a real cluster: only the
``Client`` changes (docs/python.md, "Scaling out").
"""

from __future__ import annotations

import functools
import os
from typing import Any, Sequence

from . import Learner, Model, read_traces

__all__ = ["fit_shard", "merge_models", "fit", "score"]


def fit_shard(path: str | os.PathLike[str], name: str, memory: Any, label: str | None, params: dict[str, Any]) -> Model:
    """The model of one trace file (every episode in it)."""
    return Learner(name, memory=memory, **params).fit(read_traces(path), label=label)


def merge_models(a: Model, b: Model) -> Model:
    return a.merge(b)


def _score_shard(model: Model, path: str | os.PathLike[str]) -> list[float]:
    return model.score_many(read_traces(path, schema=model.schema)).tolist()


def fit(client: Any, paths: Sequence[str | os.PathLike[str]], name: str, memory: Any = None, label: str | None = None, **params: Any) -> Model:
    """Fits learner ``name`` (a mergeable one: ``pfa`` or ``transducer``) on the trace files
    ``paths``, one task per file on ``client``'s cluster, and merges the shards' models in a
    binary tree of tasks. Returns the merged model: byte for byte the model of one fit on every
    file's traces (counts add up in any order)."""
    if not paths:
        raise ValueError("fit: no trace files")
    task = functools.partial(fit_shard, name=name, memory=memory, label=label, params=params)
    futures = client.map(task, [os.fspath(p) for p in paths], pure=False)
    while len(futures) > 1:
        merged = [client.submit(merge_models, futures[i], futures[i + 1], pure=False) for i in range(0, len(futures) - 1, 2)]
        if len(futures) % 2:
            merged.append(futures[-1])
        futures = merged
    return futures[0].result()


def score(client: Any, model: Model, paths: Sequence[str | os.PathLike[str]]) -> list[list[float]]:
    """The log-likelihood of every trace of every file under ``model``, one task per file:
    ``result[i][j]`` is the ``j``-th episode of ``paths[i]``."""
    future_model = client.scatter(model, broadcast=True)
    futures = client.map(_score_shard, [future_model] * len(paths), [os.fspath(p) for p in paths], pure=False)
    return client.gather(futures)
