"""The ``jaxcable`` command line."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence


def _paper(args: argparse.Namespace) -> int:
    import jax

    if not args.float32:
        jax.config.update("jax_enable_x64", True)
    from ._paper import format_rows, paper_rows

    rows = paper_rows(n=args.n, seed=args.seed, repeats=args.repeats)
    print(format_rows(rows, "float32" if args.float32 else "float64"))
    return 0 if all(r["not_converged"] == 0 for r in rows[:2]) else 1


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="jaxcable",
        description="Tension of suspended elastic sagging cables (Irvine model), in JAX.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    paper = sub.add_parser(
        "paper",
        help="solve the chapter's seeded test set and print accuracy, iterations, throughput",
        description=(
            "Build the chapter's test set (Sect. 15.6: x in [0.01, 10] m, z in [-10, -0.1] m, "
            "L in [0.01, 50] m, k > 0.95, steel), solve it with jaxcable and with the "
            "chapter's Algorithm 1, and print round-trip errors, iteration histograms and "
            "throughput. Exit code 1 if jaxcable leaves any cable unconverged."
        ),
    )
    paper.add_argument("--n", type=int, default=10_000, help="number of cables (default 10000)")
    paper.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    paper.add_argument("--repeats", type=int, default=5, help="timing repeats (default 5)")
    paper.add_argument("--float32", action="store_true", help="run in float32 (default float64)")
    paper.set_defaults(func=_paper)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``jaxcable`` console script; returns the exit code."""
    args = build_parser().parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
