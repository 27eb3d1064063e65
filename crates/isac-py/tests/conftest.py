"""Shared by the tests: the `isac` command of the same checkout, and the repository root."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path
from typing import List

import pytest

ROOT = Path(__file__).resolve().parents[3]


def isac_bin() -> Path:
    """The `isac` binary the Python package is compared with: ISAC_BIN, or the checkout's
    release build, brought up to date first (so that it is built from the same sources as the
    package under test)."""
    env = os.environ.get("ISAC_BIN")
    if env:
        return Path(env)
    subprocess.run(["cargo", "build", "--release", "-p", "isac-cli"], cwd=ROOT, check=True)
    return ROOT / "target" / "release" / "isac"


@pytest.fixture(scope="session")
def cli() -> Path:
    return isac_bin()


def run_cli(cli: Path, args: List[str], cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(cli), *args], cwd=cwd, capture_output=True, text=True, check=False)
