"""Shared test helpers: the reference file, steel, mpmath derivatives of eq. (15.1), the
touchdown switch of a mooring line, the straight-cable closed form of a cable robot, a
record of XLA compilations, the check of eager calls against a jitted one, and the XLA
flags of the scripts' smoke runs."""

from __future__ import annotations

import contextlib
import csv
import functools
import os
from pathlib import Path

import jax
import numpy as np
from scipy.spatial.transform import Rotation

import jaxcable
from jaxcable._fast import LEAN_COMPILER_OPTIONS

REFERENCE_CSV = Path(__file__).resolve().parent / "data" / "reference_tensions.csv"
STEEL = jaxcable.testsets.STEEL


def load_reference() -> dict[str, np.ndarray]:
    """The 250 reference cases: x, z, L (m), w (N/m), EA (N), Fx, Fz (N, 50-digit solves)."""
    with REFERENCE_CSV.open() as fh:
        rows = list(csv.DictReader(fh))
    names = {"x_m": "x", "z_m": "z", "L_m": "L", "w_N_per_m": "w", "EA_N": "EA"}
    return {names.get(k, k.split("_")[0]): np.array([float(r[k]) for r in rows]) for k in rows[0]}


def cable_from_w_EA(w, EA, g=9.81) -> jaxcable.Cable:
    """A Cable with the given weight per length and axial stiffness (A = 1 m^2)."""
    return jaxcable.Cable(mu=np.asarray(w) / g, E=np.asarray(EA), A=1.0, g=g)


def relative_force_error(Fx, Fz, Fx_ref, Fz_ref) -> np.ndarray:
    """``|(Fx, Fz) - ref| / |ref|`` per cable."""
    Fx, Fz, Fx_ref, Fz_ref = (np.asarray(a, float) for a in (Fx, Fz, Fx_ref, Fz_ref))
    return np.hypot(Fx - Fx_ref, Fz - Fz_ref) / np.hypot(Fx_ref, Fz_ref)


def touchdown_switch(z, L, w, EA):
    """x at which a line with its anchor on the seabed just touches it there: the suspended
    line's anchor tension is horizontal, Fz_O = 0, i.e. V = w L at the fairlead
    (docs/mooring.md, section 2); the height equation (15.1) with V = w L solved for H in
    closed form, then the reach."""
    W, s = w * L, w * (z - w * L**2 / (2 * EA))
    H = (W**2 - s**2) / (2 * s)
    return (H / w) * np.arcsinh(W / H) + H * L / EA


@contextlib.contextmanager
def compilations():
    """Inside the block, the names of the programs XLA compiles (appended to the list it
    yields); a program found in a cache is not compiled again."""
    names: list[str] = []

    def listen(event, duration, fun_name="", **kwargs):
        if event == "/jax/core/compile/backend_compile_duration":
            names.append(fun_name)

    jax.monitoring.register_event_duration_secs_listener(listen)
    try:
        yield names
    finally:
        jax.monitoring.unregister_event_duration_listener(listen)


def eager_prefixes(fn, arrays, program: str):
    """Eager calls ``fn(*prefixes)`` of 1-D ``arrays`` (1, 3 and all of their lanes, at
    most 256) share one compiled program named like ``program`` (the small size bucket of
    ``_solve.in_buckets``), and the lanes of the shorter calls have the bits of the call on
    all of them. Returns that call's output."""
    n = len(arrays[0])
    with compilations() as compiled:
        parts = {k: fn(*(a[:k] for a in arrays)) for k in (1, 3, n)}
    # Only the kernel: the slices and pads of the eager calls compile programs of their own.
    assert len([name for name in compiled if program in name]) <= 1, compiled
    whole = jax.tree.leaves(parts[n])
    for k, out in parts.items():
        for got, want in zip(jax.tree.leaves(out), whole, strict=True):
            np.testing.assert_array_equal(np.asarray(got), np.asarray(want)[:k])
    return parts[n]


#: Compiler options that put XLA's default CPU emitters back for one program, where the
#: run builds its programs with the lean ones (conftest.py's ``XLA_FLAGS``).
DEFAULT_EMITTERS = (
    {k: not v for k, v in LEAN_COMPILER_OPTIONS.items()}
    if os.environ.get("JAXCABLE_TESTS_LEAN_XLA") == "1"
    else {}
)


def default_jit(fn):
    """``jax.jit(fn)`` as a user's program is built: XLA's default CPU emitters, also in a
    run whose other programs use the lean ones (the reference of the eager tests, whose
    small programs are lean)."""
    return jax.jit(fn, compiler_options=DEFAULT_EMITTERS or None)


def check_eager_against_jitted(fn, arrays, program: str, jitted=None):
    """``eager_prefixes(fn, arrays, program)``, and every output leaf has the bits of
    ``jitted`` on the whole arrays: by default ``default_jit(fn)``, a user's jitted program,
    for kernels built by ``_fast.lean_jit``; pass ``jax.jit(fn)`` for a kernel built by a
    plain ``jax.jit``, whose emitters follow the run's ``XLA_FLAGS`` as that reference's
    do. Returns the jitted call's output."""
    full = (jitted or default_jit(fn))(*arrays)
    eager = eager_prefixes(fn, arrays, program)
    for got, want in zip(jax.tree.leaves(eager), jax.tree.leaves(full), strict=True):
        np.testing.assert_array_equal(np.asarray(got), np.asarray(want))
    return full


def straight_distribution(robot, pose, reference: float, external=None) -> np.ndarray:
    """Tensions (N) of a cable robot's straight cables holding ``pose`` against its weight
    and the ``external`` wrench, closest to ``reference`` (the pseudo-inverse of the
    structure matrix of chord directions), written here with NumPy and scipy's rotations,
    independently of ``jaxcable.cdpr``."""
    pose = np.asarray(pose, float)
    R = Rotation.from_rotvec(pose[3:]).as_matrix()
    B = pose[:3] + np.asarray(robot.attachments) @ R.T
    d = np.asarray(robot.anchors) - B
    u = d / np.linalg.norm(d, axis=1, keepdims=True)
    A = np.vstack([u.T, np.cross(B - pose[:3], u).T])
    weight = np.array([0.0, 0.0, -float(robot.mass * robot.g)])
    W = np.concatenate([weight, np.cross(R @ np.asarray(robot.com), weight)])
    if external is not None:
        W = W + external
    t = np.full(len(d), reference)
    return t + np.linalg.pinv(A) @ (-W - A @ t)


#: XLA's CPU flags for smoke runs of scripts (examples, benchmarks) whose tests assert no
#: number their compiled programs compute: no LLVM optimisation passes. The machine code is
#: slower and may round differently in the last digit; the programs compile in far less time.
SMOKE_XLA = ("--xla_backend_optimization_level=0",)
#: Added where this XLA knows them: its older loop emitters, the options
#: ``jaxcable._fast.lean_jit`` compiles small eager calls with (less compilation again).
SMOKE_XLA_IF_KNOWN = LEAN_COMPILER_OPTIONS


def smoke_xla_flags(env: dict[str, str]) -> str:
    """``env``'s ``XLA_FLAGS`` with :data:`SMOKE_XLA` (and the known flags of
    :data:`SMOKE_XLA_IF_KNOWN`) added, for a script run only to see it finish."""
    given = env.get("XLA_FLAGS", "")
    flags = [*SMOKE_XLA]
    if _xla_knows(tuple(SMOKE_XLA_IF_KNOWN.items())):
        flags += [f"--{k}={str(v).lower()}" for k, v in SMOKE_XLA_IF_KNOWN.items()]
    return " ".join([given, *(f for f in flags if f not in given.split())]).strip()


@functools.cache
def _xla_knows(options: tuple) -> bool:
    """Whether XLA's CPU compiler accepts ``options`` (an unknown flag in ``XLA_FLAGS`` would
    abort the child process)."""
    if jax.default_backend() != "cpu":
        return False
    try:
        jax.jit(lambda v: v + 1, compiler_options=dict(options)).lower(1.0).compile()
    except Exception:
        return False
    return True
