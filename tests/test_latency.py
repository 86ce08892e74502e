"""benchmarks/latency.py runs (small sizes, peers skipped) and writes its report."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from helpers import smoke_xla_flags

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_latency_smoke(tmp_path):
    env = {k: v for k, v in os.environ.items() if not k.startswith("JAX_COMPILATION_CACHE")}
    run = subprocess.run(
        [
            sys.executable,
            str(ROOT / "benchmarks" / "latency.py"),
            "--quick",
            "--rows",
            "120",
            "--skip",
            "numba,moorpy",
            "--out",
            str(tmp_path),
        ],
        capture_output=True,
        text=True,
        timeout=900,
        # Compiled for a smoke run (helpers.smoke_xla_flags): no timing is asserted.
        env={**env, "JAX_PLATFORMS": "cpu", "XLA_FLAGS": smoke_xla_flags(env)},
    )
    assert run.returncode == 0, run.stderr[-3000:]
    md = (tmp_path / "latency.md").read_text()
    assert md == run.stdout
    assert "| jaxcable --help |" in md and "first solve, persistent cache warm" in md
    record = json.loads((tmp_path / "latency.json").read_text())
    assert [r["what"] for r in record["rows"]][0] == "first solve, persistent cache warm"
    assert record["rows"][0]["anchor_seconds"] is None  # numba skipped
    assert set(record["big_csv"]) == {"120"}  # the 100-row file's chunk width: no compile
