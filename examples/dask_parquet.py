"""End tensions of a Parquet data set of cables with Dask: one ``solve_batched`` per partition.

Each Dask worker process imports jaxcable once, compiles once (or loads the compiled
program from the persistent compilation cache shared by the workers of one machine) and
solves its partitions on its own devices; the results stay partitioned, as Parquet.

    python examples/dask_parquet.py IN_DIR OUT_DIR            # a local cluster
    python examples/dask_parquet.py IN_DIR OUT_DIR --scheduler tcp://host:8786
    python examples/dask_parquet.py [--small]                 # a demo in a temporary folder

IN_DIR is a Parquet data set (a folder of ``*.parquet`` files) with columns x, z, L (m)
and the material mu (kg/m), E (Pa), A (m^2) (and optionally g, m/s^2); other columns are
copied through. ``--demo N`` first writes a data set of N cables of the chapter's set.
Needs ``pip install "dask[dataframe,distributed]" pyarrow``.
"""

from __future__ import annotations

import argparse
import os

import numpy as np

RESULTS = ("Fx", "Fz", "Fz_O", "iterations", "status")


def solve_partition(df):
    """The input rows (a pandas DataFrame) with the result columns added (runs on a Dask
    worker)."""
    import jax
    import pandas as pd

    jax.config.update("jax_enable_x64", True)
    import jaxcable
    from jaxcable._cache import enable_compilation_cache

    enable_compilation_cache()  # one compilation per machine, shared by its workers
    g = df["g"].to_numpy(float) if "g" in df else 9.81
    cable = jaxcable.Cable(
        mu=df["mu"].to_numpy(float), E=df["E"].to_numpy(float), A=df["A"].to_numpy(float), g=g
    )
    if len(df) == 0:
        return _with_result_columns(df)
    sol = jaxcable.solve_batched(
        df["x"].to_numpy(float), df["z"].to_numpy(float), df["L"].to_numpy(float), cable
    )
    words = np.array([s.word for s in jaxcable.Status], dtype=object)
    return df.assign(
        Fx=sol.Fx,
        Fz=sol.Fz,
        Fz_O=sol.Fz_O,
        iterations=sol.iterations,
        status=pd.array(words[sol.status.astype(np.intp)], dtype="string"),
    )


def _with_result_columns(df):
    """``df`` (no rows) with the result columns, typed: Dask's description of the output."""
    import pandas as pd

    return df.assign(
        Fx=pd.Series(dtype="float64"),
        Fz=pd.Series(dtype="float64"),
        Fz_O=pd.Series(dtype="float64"),
        iterations=pd.Series(dtype="int32"),
        status=pd.Series(dtype="string"),
    )


def write_demo(folder: str, n: int, parts: int = 4) -> None:
    """``n`` cables of the chapter's set in ``parts`` Parquet files."""
    import pandas as pd

    import jaxcable

    s = jaxcable.testsets.paper_set(n, seed=0)
    os.makedirs(folder, exist_ok=True)
    for k, idx in enumerate(np.array_split(np.arange(n), parts)):
        pd.DataFrame(
            {
                "id": idx,
                "x": s.x[idx],
                "z": s.z[idx],
                "L": s.L[idx],
                "mu": s.mu[idx],
                "E": s.E[idx],
                "A": s.A[idx],
            }
        ).to_parquet(os.path.join(folder, f"part-{k}.parquet"), index=False)


def run(in_dir: str, out_dir: str, client) -> int:
    """Solve every partition of ``in_dir`` into ``out_dir``; returns the number of rows."""
    import dask.dataframe as dd

    frame = dd.read_parquet(in_dir)
    solved = frame.map_partitions(solve_partition, meta=_with_result_columns(frame._meta))
    solved.to_parquet(out_dir, write_index=False)
    return int(dd.read_parquet(out_dir).shape[0].compute())


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("in_dir", nargs="?", help="default: a demo data set in a temporary folder")
    p.add_argument("out_dir", nargs="?")
    p.add_argument("--scheduler", help="address of a running Dask scheduler (default: local)")
    p.add_argument("--workers", type=int, default=2, help="local cluster: worker processes")
    p.add_argument("--demo", type=int, metavar="N", help="first write N demo cables to IN_DIR")
    p.add_argument("--small", action="store_true", help="a small demo (no IN_DIR given)")
    args = p.parse_args(argv)
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        print('this example needs Dask: pip install "dask[dataframe,distributed]" pyarrow')
        return
    temp = None
    if args.in_dir is None:  # the demo: a data set in a temporary folder, removed after
        import tempfile

        temp = tempfile.mkdtemp(prefix="jaxcable-dask-")
        args.in_dir, args.out_dir = os.path.join(temp, "in"), os.path.join(temp, "out")
        args.demo = args.demo or (400 if args.small else 20_000)
    elif args.out_dir is None:
        p.error("give OUT_DIR with IN_DIR")
    if args.demo:
        write_demo(args.in_dir, args.demo)
    if args.scheduler:
        client = Client(args.scheduler)
    else:
        cluster = LocalCluster(
            n_workers=args.workers, threads_per_worker=1, processes=True, host="127.0.0.1"
        )
        client = Client(cluster)
    with client:
        n = run(args.in_dir, args.out_dir, client)
    where = "a demo folder, now removed" if temp is not None else args.out_dir
    print(f"solved {n} cables into {where}")
    if temp is not None:
        import shutil

        shutil.rmtree(temp)


if __name__ == "__main__":
    main()
