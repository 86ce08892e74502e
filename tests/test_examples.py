"""Every script in examples/ runs (with --small where it takes one), so examples never rot."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = sorted((Path(__file__).resolve().parents[1] / "examples").glob("*.py"))


def _takes_small(path: Path) -> bool:
    return "--small" in path.read_text()


@pytest.mark.parametrize("script", EXAMPLES, ids=[p.name for p in EXAMPLES])
def test_example_runs(script, tmp_path):
    args = [sys.executable, str(script)]
    if _takes_small(script):
        args.append("--small")
    text = script.read_text()
    if "--out-dir" in text:
        args += ["--out-dir", str(tmp_path)]
    elif "--out" in text:
        args += ["--out", str(tmp_path / "figure.png")]
    env = {"MPLBACKEND": "Agg", "PATH": "", "HOME": str(tmp_path), "JAX_PLATFORMS": "cpu"}
    res = subprocess.run(args, capture_output=True, text=True, env=env, cwd=tmp_path, timeout=600)
    assert res.returncode == 0, res.stderr[-3000:]
    assert res.stdout.strip() or list(tmp_path.iterdir()), "the example produced nothing"
