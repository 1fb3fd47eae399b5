"""Shared fixtures: the repository, the `nimbus` binary to compare against,
and helpers to run it. The tests never skip: a missing binary is an error.
"""

import json
import os
import pathlib
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def root():
    return ROOT


@pytest.fixture(scope="session")
def nimbus_bin():
    b = os.environ.get("NIMBUS_BIN") or str(ROOT / "target" / "debug" / "nimbus")
    assert os.path.isfile(b), f"the nimbus binary {b} is missing: build it, or set NIMBUS_BIN"
    return b


@pytest.fixture(scope="session")
def run_cli(nimbus_bin):
    """Runs `nimbus ARGS...`; returns the completed process."""

    def run(*args, check=True, cwd=None):
        p = subprocess.run([nimbus_bin, *map(str, args)], capture_output=True, text=True, cwd=cwd)
        if check:
            assert p.returncode == 0, f"nimbus {args} failed ({p.returncode}):\n{p.stderr}"
        return p

    return run


@pytest.fixture(scope="session")
def shade_cli(run_cli):
    """`nimbus shade ARGS... --json`, one dict per point."""

    def shade(*args):
        out = run_cli("shade", *args, "--json").stdout
        return [json.loads(line) for line in out.splitlines() if line.strip()]

    return shade
