"""Training and scoring over 24 Parquet shards on a Dask LocalCluster of worker processes: the
results equal the single-process fit, byte for byte."""

from __future__ import annotations

import pytest

import lfo
import lfo.distributed

distributed = pytest.importorskip("distributed", reason="dask.distributed is not installed (pip install 'dask[distributed]')")

SHARDS = 24


@pytest.fixture(scope="module")
def shards(tmp_path_factory):
    folder = tmp_path_factory.mktemp("shards")
    maps = lfo.names("maps")
    paths = []
    for i in range(SHARDS):
        traces = [lfo.simulate(map=maps[(i + j) % len(maps)], strategy="rnd_zigzag", steps=400 + 10 * j, seed=100 * i + j) for j in range(3)]
        path = folder / f"shard{i:02}.parquet"
        lfo.write_traces(path, traces)
        paths.append(path)
    return paths


@pytest.fixture(scope="module")
def client():
    with distributed.LocalCluster(n_workers=3, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        with distributed.Client(cluster) as c:
            yield c


@pytest.mark.parametrize("name,memory", [("transducer", 3), ("pfa", 2), ("transducer", "3,2")])
def test_a_fit_over_the_cluster_is_the_single_process_fit(client, shards, name, memory):
    assert len(client.scheduler_info()["workers"]) == 3
    everything = [t for p in shards for t in lfo.read_traces(p)]
    local = lfo.learner(name, memory=memory).fit(everything)
    merged = lfo.distributed.fit(client, shards, name, memory=memory)
    assert merged.to_json() == local.to_json()
    scores = lfo.distributed.score(client, merged, shards)
    assert [s for shard in scores for s in shard] == local.score_many(everything).tolist()


def test_models_that_do_not_add_up_are_refused_on_the_cluster(client, shards):
    with pytest.raises(ValueError, match="do not merge"):
        lfo.distributed.fit(client, shards[:2], "ctx")
