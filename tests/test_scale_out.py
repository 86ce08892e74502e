"""The scale-out recipe of docs/howto/scale-out.md: Dask ``map_partitions`` over a Parquet
data set (examples/dask_parquet.py) on a local loopback cluster gives, row for row, the
bits of ``jaxcable.solve`` (skipped without Dask)."""

import os
import subprocess
import sys
from pathlib import Path

import jax
import numpy as np
import pytest

import jaxcable as jc

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "dask_parquet.py"


@pytest.mark.slow
def test_dask_example_solves_every_partition(tmp_path):
    pytest.importorskip("dask.distributed")
    pytest.importorskip("dask.dataframe")
    pq = pytest.importorskip("pyarrow.parquet")
    in_dir, out_dir = tmp_path / "in", tmp_path / "out"
    env = {**os.environ, "JAX_PLATFORMS": "cpu", "JAXCABLE_CACHE_DIR": str(tmp_path / "cache")}
    run = subprocess.run(
        [sys.executable, str(EXAMPLE), str(in_dir), str(out_dir), "--demo", "300"],
        capture_output=True,
        text=True,
        timeout=900,
        env=env,
        cwd=tmp_path,
    )
    assert run.returncode == 0, run.stderr[-3000:]
    assert "solved 300 cables" in run.stdout
    table = pq.read_table(out_dir).to_pandas().sort_values("id")
    assert table["id"].tolist() == list(range(300))  # every row, once
    s = jc.testsets.paper_set(300, seed=0)  # the demo's data set
    ref = jax.jit(jc.solve)(s.x, s.z, s.L, s.cable)
    np.testing.assert_array_equal(table["x"].to_numpy(), s.x)
    np.testing.assert_array_equal(table["Fx"].to_numpy(), np.asarray(ref.Fx))
    np.testing.assert_array_equal(table["Fz"].to_numpy(), np.asarray(ref.Fz))
    assert table["status"].tolist() == [jc.status_word(c) for c in np.asarray(ref.status)]
