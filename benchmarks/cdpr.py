"""Cable robots: the cost of one inverse kinetostatics step and of a workspace sweep.

For the 8-cable building robot of ``jaxcable.cdpr.examples``, at one pose, warm (compiled,
then timed; median of interleaved rounds, so the three share the machine's drift):

* ``inverse_kinetostatics`` with sagging cables (exact equilibrium, the commanded lengths),
* the straight-cable closed form (``inverse_kinetostatics(..., cable_model="straight")``:
  tensions with chord directions and spring lengths), the baseline of the ratios,
* the forward ``equilibrium`` from a start 1 cm off, for the lengths the inverse returned.

Then ``wrench_feasible_workspace`` over ``--poses`` random poses in a box around the
robot's workspace, with the default ``first_steps=3`` (every pose of a chunk gets three
Newton steps, the ones still running are finished in groups) and with one loop of at most
ten steps over the whole chunk (``first_steps=10``): warm time per pose (the sweep run a
second time), extrapolated to 1e6 poses, the ratio to the straight-cable workspace (closed
form with chord directions, the same poses and chunks, timed in the same run), the
fractions of feasible, infeasible and not converged poses with the straight-cable verdict
beside them, and the compilation time apart (the first sweep's time less the warm one).

    python benchmarks/cdpr.py                      # one core, about 3 minutes (compilation)
    python benchmarks/cdpr.py --poses 4096 --quick # smoke test

Writes ``out/benchmarks/cdpr.md`` (git-ignored; ``--out FILE`` elsewhere,
``--update-results`` the committed ``benchmarks/results/cdpr.md``).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import _common  # noqa: E402
import _timing  # noqa: E402


def _parse(argv):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--rounds", type=int, default=31, help="rounds of the interleaved timing")
    p.add_argument("--poses", type=int, default=32768, help="poses of the workspace sweep")
    p.add_argument("--chunk", type=int, default=2048, help="poses per compiled call")
    p.add_argument("--sweeps", type=int, default=3, help="warm runs of each workspace sweep")
    p.add_argument("--quick", action="store_true", help="few rounds (smoke test)")
    p.add_argument("--all-cores", action="store_true", help="do not pin to one core")
    _common.add_output_options(p, "cdpr.md")
    a = p.parse_args(argv)
    if a.quick:
        a.rounds, a.sweeps = 2, 1
    return a


def main(argv=None) -> str:
    a = _parse(argv)
    load_start = os.getloadavg()[0]
    _timing.setup(one_core=not a.all_cores)
    import jax
    import jax.numpy as jnp
    import numpy as np

    from jaxcable import cdpr
    from jaxcable.cdpr._inverse import straight_distribution

    robot = cdpr.examples.building_robot()
    pose = jnp.array([2.0, 1.0, 8.0, 0.02, -0.01, 0.03])
    t_min, t_max = 200.0, 5000.0
    inverse = jax.jit(lambda p: cdpr.inverse_kinetostatics(robot, p, t_min, t_max))
    straight = jax.jit(
        lambda p: cdpr.inverse_kinetostatics(robot, p, t_min, t_max, cable_model="straight")
    )
    sol = inverse(pose)
    assert int(sol.status) == 0, "the benchmark pose must be feasible"
    start = pose + 0.01
    forward = jax.jit(lambda L, p0: cdpr.equilibrium(robot, L, p0))
    eq = forward(sol.lengths, start)
    pose_error = float(jnp.abs(eq.pose - pose).max())
    times = _timing.interleaved_medians(
        {
            "inverse": lambda: inverse(pose),
            "straight": lambda: straight(pose),
            "forward": lambda: forward(sol.lengths, start),
        },
        rounds=a.rounds,
    )
    base = times["straight"]
    rows = [
        [
            "`inverse_kinetostatics` (Irvine, exact)",
            _timing.fmt_time(times["inverse"]),
            f"**{times['inverse'] / base:.2f}x**",
            f"{int(sol.iterations)} Newton steps",
        ],
        [
            "straight-cable closed form",
            _timing.fmt_time(base),
            "1.00x",
            "",
        ],
        [
            "forward `equilibrium`, start 1 cm off",
            _timing.fmt_time(times["forward"]),
            f"{times['forward'] / base:.2f}x",
            f"{int(eq.iterations)} Newton steps, pose error {pose_error:.1e} m",
        ],
    ]

    # Workspace sweep: random poses in a box a little larger than the nominal workspace.
    rng = np.random.default_rng(0)
    n = a.poses
    poses = np.zeros((n, 6))
    poses[:, 0] = rng.uniform(-14.0, 14.0, n)
    poses[:, 1] = rng.uniform(-10.0, 10.0, n)
    poses[:, 2] = rng.uniform(2.0, 16.0, n)
    chunk = min(a.chunk, n)
    # Baseline in the same run: the straight-cable workspace (the closed form with chord
    # directions and its margin, jitted and vmapped over the same chunks).
    ref = jnp.full((robot.num_cables,), 0.5 * (t_min + t_max))

    def straight_margin(p):
        t = straight_distribution(robot, p, jnp.zeros(6), ref)
        return jnp.min(jnp.minimum(t - t_min, t_max - t))

    straight_ws = jax.jit(jax.vmap(straight_margin))

    def straight_sweep():
        return np.concatenate(
            [np.asarray(straight_ws(poses[s : s + chunk])) for s in range(0, n, chunk)]
        )

    # The default (three steps for every lane, the rest in groups) against one loop of
    # max_steps over each whole chunk, and the straight-cable sweep. The first run of each
    # compiles (every chunk width it meets); then --sweeps interleaved warm runs, median.
    variants = {
        "grouped (first_steps=3, default)": dict(first_steps=3),
        "one loop per chunk (first_steps=10)": dict(first_steps=10),
    }
    runs = {
        name: (
            lambda kw=kw: cdpr.wrench_feasible_workspace(
                robot, poses, t_min, t_max, chunk=chunk, **kw
            )
        )
        for name, kw in variants.items()
    }
    runs["straight"] = straight_sweep
    first, results, warm = {}, {}, {name: [] for name in runs}
    for name, run in runs.items():
        t0 = time.perf_counter()
        results[name] = run()
        first[name] = time.perf_counter() - t0
    for _ in range(a.sweeps):
        for name, run in runs.items():
            t0 = time.perf_counter()
            run()
            warm[name].append(time.perf_counter() - t0)
    warm = {name: statistics.median(v) for name, v in warm.items()}
    m_straight, straight_time = results["straight"], warm["straight"]
    straight_first = first["straight"] - straight_time
    ws_rows = []
    for name in variants:
        ws, sweep = results[name], warm[name]
        per_pose = sweep / n
        counts = np.bincount(ws.status, minlength=4) / n
        assert np.array_equal(ws.feasible_straight, m_straight >= 0)
        ws_rows.append(
            [
                name,
                _timing.fmt_time(sweep),
                _timing.fmt_time(per_pose),
                f"{per_pose * 1e6:.0f} s",
                f"{sweep / straight_time:.1f}x",
                f"{counts[0]:.3f}",
                f"{counts[3]:.3f}",
                f"{counts[1]:.4f}",
                f"{ws.feasible_straight.mean():.3f}",
                f"{int((ws.feasible != ws.feasible_straight).sum())}",
                f"{first[name] - sweep:.0f} s",
            ]
        )
    ws_rows.append(
        [
            "straight-cable workspace (baseline)",
            _timing.fmt_time(straight_time),
            _timing.fmt_time(straight_time / n),
            f"{straight_time / n * 1e6:.0f} s",
            "1.0x",
            "",
            "",
            "",
            f"{(m_straight >= 0).mean():.3f}",
            "",
            f"{straight_first:.0f} s",
        ]
    )
    text = "\n\n".join(
        [
            "# Cable robots: inverse kinetostatics and workspace",
            f"Machine: {_timing.machine()}. "
            f"Command: `python benchmarks/cdpr.py --rounds {a.rounds} --poses {a.poses} "
            f"--chunk {a.chunk} --sweeps {a.sweeps}`{' --all-cores' if a.all_cores else ''}. "
            f"Load average (1 min) {load_start:.1f} at the start, "
            f"{os.getloadavg()[0]:.1f} at the end.",
            "## One inverse step (8-cable building robot, one pose, warm)",
            "Median of interleaved rounds; ratios to the straight-cable closed form timed in "
            "the same run (target: the exact inverse <= 10x).",
            _timing.markdown_table(["call", "time", "ratio", "note"], rows),
            "## Workspace sweep",
            f"`wrench_feasible_workspace` on {n} random poses, tension limits "
            f"[{t_min:g}, {t_max:g}] N, gravity only, chunks of {chunk} poses. Time: median "
            f"of {a.sweeps} warm runs of the whole sweep, interleaved with the other rows; "
            "compilation: the first run's time less the warm one (listed last). Fractions of "
            "the poses by status: feasible (OK), infeasible (OUT_OF_RANGE: the closest "
            "distribution "
            "leaves the limits or asks a cable to push), not converged; then the straight-cable "
            "feasible fraction and the poses whose sag and straight verdicts differ. The ratio "
            "is to the straight-cable workspace over the same poses and chunks, timed in the "
            "same run (target: 1e6 poses in under a minute, 60 us per pose).",
            _timing.markdown_table(
                [
                    "sweep",
                    "time",
                    "per pose",
                    "1e6 poses (extrapolated)",
                    "ratio to straight",
                    "feasible",
                    "infeasible",
                    "not converged",
                    "feasible, straight",
                    "verdicts that differ",
                    "compilation",
                ],
                ws_rows,
            ),
        ]
    )
    return _timing.emit(text + "\n", _common.output_path(a, "cdpr.md"))


if __name__ == "__main__":
    main()
