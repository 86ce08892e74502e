"""``jaxcable solve`` killed mid-run (SIGINT, SIGTERM) leaves the old output or none, and a
reader that stops early (``| head -1``) gives exit 141.

Each test starts the command in a subprocess on a generated table big enough to still be
running when the signal comes; the compilation is shared through JAX's persistent cache."""

import os
import signal
import subprocess
import sys
import time

import pytest

STEEL_FLAGS = ["--mu", "0.079", "--E", "100e9", "--A", "1.2566e-5"]
ROWS = 100_000

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    """A directory with a big input table and a JAX compilation cache."""
    root = tmp_path_factory.mktemp("signals")
    cells = ("5,-2,8", "3,1,4.5", "7.5,-0.5,9")
    lines = ["id,x,z,L,note"] + [f"{i},{cells[i % 3]},row {i}" for i in range(ROWS)]
    (root / "big.csv").write_text("\n".join(lines) + "\n")
    (root / "cache").mkdir()
    return root


def _command(workdir, *args):
    env = {
        **os.environ,
        "JAX_PLATFORMS": "cpu",
        "JAX_COMPILATION_CACHE_DIR": str(workdir / "cache"),
    }
    argv = [sys.executable, "-m", "jaxcable.cli", "solve", "-i", str(workdir / "big.csv")]
    return [*argv, *args, *STEEL_FLAGS], env


@pytest.mark.parametrize(
    ("signum", "fmt", "old"),
    [(signal.SIGINT, "csv", b"old contents\n"), (signal.SIGTERM, "parquet", None)],
    ids=["SIGINT-csv-existing", "SIGTERM-parquet-new"],
)
def test_killed_run_leaves_the_old_output_or_none(workdir, signum, fmt, old):
    out_dir = workdir / f"out-{signum}"
    out_dir.mkdir()
    target = out_dir / f"tensions.{fmt}"
    if old is not None:
        target.write_bytes(old)
    if fmt == "parquet":
        pytest.importorskip("pyarrow")
    argv, env = _command(workdir, "-o", str(target), "--chunk-size", "64", "-q")
    proc = subprocess.Popen(argv, env=env, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 240
        while not [n for n in os.listdir(out_dir) if n.endswith(".tmp")]:  # rows are written
            assert proc.poll() is None, proc.stderr.read().decode()
            assert time.monotonic() < deadline
            time.sleep(0.05)
        time.sleep(0.5)
        assert proc.poll() is None, "the run ended before the signal: make the table bigger"
        proc.send_signal(signum)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        proc.stderr.close()
    err = err.decode()
    assert proc.returncode == 128 + signum, err
    name = signal.Signals(signum).name
    assert err.strip().splitlines() == [f"jaxcable solve: interrupted ({name})"], err
    assert os.listdir(out_dir) == ([] if old is None else [target.name])
    if old is not None:
        assert target.read_bytes() == old


def test_reader_that_stops_early_gives_141(workdir):
    """``jaxcable solve -i big.csv -o - | head -1``: the SIGPIPE convention."""
    argv, env = _command(workdir, "-o", "-")
    proc = subprocess.Popen(argv, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        first = proc.stdout.readline()
        proc.stdout.close()  # as head does after one line
        err = proc.stderr.read().decode()
        proc.wait(timeout=240)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        proc.stderr.close()
    assert first == b"id,x,z,L,note,Fx,Fz,Fx_O,Fz_O,T_end,T_O,iterations,converged,status\n"
    assert proc.returncode == 141, err
    assert err == "", err
