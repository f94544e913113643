"""The cost of Python around the library: scoring 600 traces of 1500 observations (Testing Group
2's size) against six transducers (Model 3), one per thesis strategy.

Three ways, in one process, each the best of several repeats:
- ``in Rust``: ``Model.score_many(traces)``, one call per model, the loop in Rust (the library's
  own in-process time, as ``lfo recognize`` spends it; the criterion bench
  ``cargo bench -p lfo --bench scoring`` measures the same work without Python);
- ``per trace``: ``model.score(trace)`` from a Python loop, 3600 calls;
- ``recognize``: ``lfo.recognize(models, trace)`` per trace, 600 calls (each builds the JSON
  answer and parses it back).

Run: ``python python/bench/score_overhead.py`` (after ``pip install ./python``).
"""

from __future__ import annotations

import time

import lfo

STRATEGIES = ["walk", "rnd_walk", "crash", "rnd_crash", "zigzag", "rnd_zigzag"]


def data():
    maps = lfo.names("maps")
    models = [
        lfo.learner("transducer", memory=3).fit([lfo.simulate(map=m, strategy=s, steps=1500, seed=1000 + j) for j, m in enumerate(maps)])
        for s in STRATEGIES
    ]
    traces = [lfo.simulate(map=maps[i % 6], strategy=STRATEGIES[i // 100], steps=1500, seed=i) for i in range(600)]
    return models, traces


def best(fs, rounds=15):
    """The least time of each function over `rounds` rounds, the functions taking turns in each
    round (after one warm-up call each), so that a slow spell of the machine hits all alike."""
    for f in fs:
        f()
    times = [float("inf")] * len(fs)
    for _ in range(rounds):
        for i, f in enumerate(fs):
            start = time.perf_counter()
            f()
            times[i] = min(times[i], time.perf_counter() - start)
    return times


def main():
    models, traces = data()
    rust, loop, rec = best(
        [
            lambda: [m.score_many(traces) for m in models],
            lambda: [[m.score(t) for t in traces] for m in models],
            lambda: [lfo.recognize(models, t) for t in traces],
        ]
    )
    print(f"600 traces x 6 transducers ({600 * 1500 * 6 / 1e6:.1f} M scored observations)")
    print(f"  in Rust (score_many):  {rust * 1e3:8.2f} ms")
    print(f"  per trace (score):     {loop * 1e3:8.2f} ms  ({100 * (loop / rust - 1):+.1f}%)")
    print(f"  recognize per trace:   {rec * 1e3:8.2f} ms  ({100 * (rec / rust - 1):+.1f}%)")


if __name__ == "__main__":
    main()
