"""The examples run, as a user runs them."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def run(script: str, *args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, str(EXAMPLES / script), *args], cwd=cwd, capture_output=True, text=True, check=False
    )


def test_fig3_at_ten_thousand_trials(tmp_path: Path) -> None:
    out = run("fig3.py", "--trials", "10000", "--out", str(tmp_path / "fig3.png"), cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert "Proposed (rho = K)" in out.stdout and "Benchmark 3" in out.stdout
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        pytest.skip("matplotlib is not installed: the figure is not drawn")
    assert (tmp_path / "fig3.png").read_bytes()[1:4] == b"PNG"


def test_bring_your_own_channel(tmp_path: Path) -> None:
    out = run("own_channel.py", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert "noise-free" in out.stdout and "shadowing" in out.stdout


ROOT = Path(__file__).resolve().parents[3]


@pytest.mark.parametrize("readme", ["README.md", "crates/isac-py/README.md", "docs/python.md"])
def test_the_python_blocks_of_the_readmes_run(readme: str) -> None:
    """Each ```python block of the READMEs and of docs/python.md runs as written, from the repository root."""
    text = (ROOT / readme).read_text(encoding="utf-8")
    blocks = [b.split("```", 1)[0] for b in text.split("```python\n")[1:]]
    assert blocks, f"no python block in {readme}"
    for block in blocks:
        out = subprocess.run([sys.executable, "-c", block], cwd=ROOT, capture_output=True, text=True, check=False)
        assert out.returncode == 0, f"{readme} block failed:\n{block}\n--- stderr:\n{out.stderr}"
