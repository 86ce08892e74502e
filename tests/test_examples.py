"""Every script in examples/ runs (with --small where it takes one), so examples never rot;
run as the README says, none writes into the repository's tracked files; the numbers that
Markdown files quote from committed figures agree with the JSON written beside them."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import figure_numbers
import jax
import numpy as np
import pytest
from helpers import smoke_xla_flags

import jaxcable as jc

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = sorted((ROOT / "examples").glob("*.py"))
# JSON files of numbers written beside committed figures (by the command each one names).
FIGURE_NUMBERS = [
    ROOT / "examples" / "images" / "profile.json",
    ROOT / "examples" / "images" / "cdpr_calibration.json",
    ROOT / "examples" / "images" / "cdpr_workspace.json",
    ROOT / "examples" / "images" / "cdpr_pulleys.json",
    ROOT / "examples" / "images" / "mooring_line.json",
    ROOT / "benchmarks" / "results" / "paper_times.json",
]


# The test run's JAX compilation cache (conftest.py): the examples load the programs the
# tests and the other examples compiled instead of compiling them again.
SHARED_CACHE = {
    k: v for k, v in os.environ.items() if k.startswith(("JAX_COMPILATION_CACHE", "JAX_PERSIST"))
}


def _git_status() -> str | None:
    """``git status --porcelain`` of the repository, or None outside a git checkout."""
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        return None
    res = subprocess.run(
        ["git", "status", "--porcelain", "--untracked-files=all"],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    return res.stdout if res.returncode == 0 else None


def _run(args, tmp_path):
    """Run a script from an empty working directory, HOME elsewhere (matplotlib's cache),
    compiled for a smoke run (``helpers.smoke_xla_flags``: no test asserts a number an
    example computes; the functions they call are checked in the other test files)."""
    cwd, home = tmp_path / "cwd", tmp_path / "home"
    cwd.mkdir(exist_ok=True)
    home.mkdir(exist_ok=True)
    env = {"MPLBACKEND": "Agg", "PATH": "", "HOME": str(home), "JAX_PLATFORMS": "cpu"}
    env.update(SHARED_CACHE)
    env["XLA_FLAGS"] = smoke_xla_flags(os.environ)
    return subprocess.run(
        [sys.executable, *args], capture_output=True, text=True, env=env, cwd=cwd, timeout=900
    )


@pytest.mark.slow
@pytest.mark.parametrize("script", EXAMPLES, ids=[p.name for p in EXAMPLES])
def test_example_runs(script, tmp_path):
    """Each example, with ``--small`` where it takes one, and without ``--out``: its default
    output folder is git-ignored, so ``git status`` does not change."""
    args = [str(script)]
    if "--small" in script.read_text():
        args.append("--small")
    before = _git_status()
    res = _run(args, tmp_path)
    assert res.returncode == 0, res.stderr[-3000:]
    assert res.stdout.strip(), "the example printed nothing"
    assert list((tmp_path / "cwd").iterdir()) == [], "the example wrote into its working dir"
    if before is not None:
        assert _git_status() == before, "the example changed tracked or unignored files"
    if script.name == "cdpr_workspace.py":
        # Both slices of the --small grids (48 x 36 poses) run to the end: they once waited
        # forever inside the first chunk's execution (the time limit of _run fails a hang).
        rows = [line.split() for line in res.stdout.splitlines()]
        poses = {row[0]: int(row[1]) for row in rows if row[:1] in (["horizontal"], ["vertical"])}
        assert poses == {"horizontal": 48 * 36, "vertical": 48 * 36}, res.stdout


@pytest.mark.slow
def test_example_out_folder(tmp_path):
    """``--out DIR`` puts the figure and its numbers there."""
    out = tmp_path / "figures"
    res = _run([str(ROOT / "examples" / "profile.py"), "--small", "--out", str(out)], tmp_path)
    assert res.returncode == 0, res.stderr[-3000:]
    png = (out / "profile.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 5000
    numbers = json.loads((out / "profile.json").read_text())
    assert numbers["figures"] == ["profile.png"]
    # The legend of the soft panel quotes T_O of the EA = 20 N cord; its end tensions obey
    # the weight balance Fz - Fz_O = w L, hence T_O > T_end for this downward chord.
    soft = numbers["soft"]["EA = 20 N"]
    assert soft["T_O"] > soft["T_end"] > 0


@pytest.mark.parametrize("path", FIGURE_NUMBERS, ids=[p.name for p in FIGURE_NUMBERS])
def test_committed_figure_numbers(path):
    """Each committed JSON names the figures it describes, which are committed beside it."""
    numbers = json.loads(path.read_text())
    assert numbers["command"].startswith("python ")
    for name in numbers["figures"]:
        assert (path.parent / name).stat().st_size > 1000


def test_markdown_quotes_match_figure_numbers():
    """Numbers quoted in marked blocks of any Markdown file match the committed JSON."""
    assert figure_numbers.check_files(figure_numbers.markdown_files()) == []


def test_figure_numbers_checker(tmp_path):
    """The checker accepts a number at its written precision and flags stale ones."""
    (tmp_path / "f.json").write_text(json.dumps({"a": {"b": 10.7049}, "n": 1234567}))
    good = (
        "<!-- numbers: f.json -->\n| x | 10.7<!-- a.b --> | 10.70 <!-- a.b --> |"
        " 1,234,567<!-- n --> | 1.2e6<!-- n --> |\n<!-- /numbers -->"
    )
    assert figure_numbers.check_text(good, root=tmp_path) == []
    stale = "<!-- numbers: f.json -->\n49.0<!-- a.b --> and 10.71<!-- a.b -->\n<!-- /numbers -->"
    errors = figure_numbers.check_text(stale, root=tmp_path)
    assert len(errors) == 2 and "quoted as 49.0" in errors[0]
    assert figure_numbers.check_text("<!-- numbers: f.json -->\n<!-- /numbers -->", root=tmp_path)
    assert figure_numbers.check_text(
        "<!-- numbers: f.json -->1<!-- a.c --><!-- /numbers -->", root=tmp_path
    )
    assert figure_numbers.check_text(
        "<!-- numbers: nope.json -->1<!-- a --><!-- /numbers -->", root=tmp_path
    )


@pytest.mark.slow
def test_dask_example_solves_every_partition(tmp_path):
    """The scale-out recipe of docs/howto/scale-out.md: Dask ``map_partitions`` over a
    Parquet data set on a local loopback cluster gives, row for row, the bits of
    ``jaxcable.solve`` (skipped without Dask)."""
    pytest.importorskip("dask.distributed")
    pytest.importorskip("dask.dataframe")
    pq = pytest.importorskip("pyarrow.parquet")
    in_dir, out_dir = tmp_path / "in", tmp_path / "out"
    env = {**os.environ, "JAX_PLATFORMS": "cpu", "JAXCABLE_CACHE_DIR": str(tmp_path / "cache")}
    run = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "dask_parquet.py"), str(in_dir), str(out_dir)]
        + ["--demo", "300"],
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
