"""Shared helpers of the Python tests."""

import os
import pathlib
import shutil

import pytest

REPO = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def blimp_binary() -> pathlib.Path:
    """The `blimp` command line: $BLIMP_BIN, else the workspace's release or
    debug build, else the one on PATH (CI builds it before the Python tests)."""
    candidates = [os.environ.get("BLIMP_BIN")]
    candidates += [str(REPO / "target" / kind / "blimp") for kind in ("release", "debug")]
    candidates.append(shutil.which("blimp"))
    for candidate in candidates:
        if candidate and os.access(candidate, os.X_OK):
            return pathlib.Path(candidate)
    pytest.fail("no `blimp` binary: run `cargo build` first or set BLIMP_BIN")
