"""Shared helpers of the Python tests."""

import os
import pathlib
import shutil
import socket
import subprocess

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


def free_port() -> int:
    """A UDP port on loopback that nothing listens on now."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def link_key(tmp_path, blimp_binary) -> pathlib.Path:
    """A new link key file, written by `blimp keygen`."""
    path = tmp_path / "link.key"
    subprocess.run([str(blimp_binary), "keygen", "--out", str(path)], check=True, capture_output=True)
    return path
