"""Shared fixtures: the `lfo` command line, for tests that check the package against it."""

from __future__ import annotations

import os
import pathlib
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


def _cli_path() -> pathlib.Path | None:
    given = os.environ.get("LFO_CLI")
    if given:
        return pathlib.Path(given)
    for profile in ("release", "debug"):
        p = ROOT / "target" / profile / "lfo"
        if p.exists():
            return p
    return None


@pytest.fixture(scope="session")
def cli():
    """Runs the `lfo` binary (LFO_CLI, else target/release/lfo of the repository) and returns its
    stdout. Tests using it are skipped, with the reason, when no binary is built; CI sets LFO_CLI,
    and then a missing binary is a failure."""
    path = _cli_path()
    if path is None or not path.exists():
        if os.environ.get("LFO_CLI"):
            pytest.fail(f"LFO_CLI={os.environ['LFO_CLI']} does not exist")
        pytest.skip("no lfo binary: build it with `cargo build --release` (or set LFO_CLI)")

    def run(*args: str, cwd: pathlib.Path | None = None) -> str:
        done = subprocess.run([str(path), *map(str, args)], capture_output=True, text=True, cwd=cwd)
        if done.returncode != 0:
            raise AssertionError(f"lfo {' '.join(map(str, args))} failed: {done.stderr}")
        return done.stdout

    return run
