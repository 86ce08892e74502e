"""``solve``: geometry and material in, tension out (Algorithm 1, Sect. 15.5, made robust)."""

from __future__ import annotations

import functools
import inspect

import jax
import jax.numpy as jnp
import numpy as np
from jax.typing import ArrayLike

from ._cable import Cable, is_dry
from ._fast import Kernels, kernels, lean_jit
from ._inputs import DTYPES as DTYPES
from ._inputs import POSITIVE as POSITIVE
from ._inputs import CableInputs
from ._inputs import as_input as as_input
from ._inputs import broken_lanes as broken_lanes
from ._inputs import broken_rule as broken_rule
from ._inputs import is_concrete as is_concrete
from ._inputs import prepare_inputs as prepare_inputs
from ._inputs import rule as rule
from ._inputs import sanitize as sanitize
from ._lanes import CHUNK
from ._model import forces_from_psi
from ._options import Options
from ._options import check_tol as check_tol
from ._psi import root_psi
from ._solution import Solution, Status


def check_options(
    method: str, basis: str, algorithm: str, max_iter: int, tol: float | None = None
) -> None:
    """Raise ``ValueError`` for an unknown option (these are static, never traced)."""
    Options(method=method, basis=basis, algorithm=algorithm, tol=tol, max_iter=max_iter)


def options_of(caller: str, options: Options | None, **named) -> Options:
    """The ``Options`` of a call: ``options`` if given (then every keyword option must be
    left at its default), else the keyword options ``named``."""
    if options is None:
        return Options(**named)
    if not isinstance(options, Options):
        raise TypeError(f"{caller}: options must be a jaxcable.Options, got {options!r}")
    default = Options()
    changed = sorted(k for k, v in named.items() if v != getattr(default, k))
    if changed:
        raise TypeError(f"{caller}: pass options= or the keyword options {changed}, not both")
    return options


#: MoorPy's catenary() argument names and what to pass to jaxcable instead.
_FOREIGN_NAMES = {
    "XF": "x (horizontal distance, m)",
    "ZF": "z (height of the end above O, m, up positive)",
    "EA": "cable=Cable(mu=..., E=EA, A=1.0)",
    "W": "cable=Cable(mu=W / 9.81, E=..., A=...) (W is the wet weight per metre, N/m)",
    "w": "cable=Cable(mu=w / g, ...)",
    "CB": "seabed=jaxcable.Seabed(friction=CB) (or jaxcable.moorpy.catenary)",
    "HF": "nothing: the tension is the output (Solution.Fx)",
    "VF": "nothing: the tension is the output (Solution.Fz)",
    "Tol": "tol=...",
    "MaxIter": "max_iter=...",
}


def friendly_arguments(fn):
    """Wrap a public function so that a call with arguments it does not take raises a
    ``TypeError`` that says what to pass (MoorPy's ``XF=``, ``EA=`` ... named)."""
    signature = inspect.signature(fn)

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except TypeError as err:
            try:
                signature.bind(*args, **kwargs)
            except TypeError as binding:
                raise TypeError(_explain(fn.__name__, signature, kwargs, binding)) from None
            if any(k in _FOREIGN_NAMES for k in kwargs):  # taken by **options, then refused
                raise TypeError(_explain(fn.__name__, signature, kwargs, err)) from None
            raise

    return wrapper


def _explain(name, signature, kwargs, binding) -> str:
    hints = [f"{k}= -> {_FOREIGN_NAMES[k]}" for k in kwargs if k in _FOREIGN_NAMES]
    text = f"{name}: {binding} (see help(jaxcable.{name}))"
    if hints:
        text += "; jaxcable's names: " + "; ".join(hints)
    return text


def check_cable(caller: str, cable) -> None:
    """Raise ``TypeError`` unless ``cable`` is a ``Cable``."""
    if not isinstance(cable, Cable):
        raise TypeError(
            f"{caller}: cable must be a jaxcable.Cable(mu=kg/m, E=Pa, A=m^2, g=9.81), got "
            f"{type(cable).__name__}; e.g. Cable(mu=0.079, E=100e9, A=1.2566e-5)"
        )


@friendly_arguments
def solve(
    x: ArrayLike,
    z: ArrayLike,
    L: ArrayLike,
    cable: Cable,
    *,
    method: str = "secant",
    basis: str = "power",
    tol: float | None = None,
    max_iter: int = 25,
    algorithm: str = "robust",
    fast: bool = True,
    options: Options | None = None,
    seabed=None,
) -> Solution:
    """Tension in a suspended elastic cable from its end position: the inverse of (15.1).

    The O end is at the origin; the other end is at ``(x, z)`` (m, ``x > 0``, ``z`` up,
    gravity down); ``L`` is the unstrained length (m) and ``cable`` the material. Inputs
    broadcast against each other (scalars or arrays of any shape, including ``Cable``
    fields); one compiled call solves the whole array, arrays of more than 2048 cables
    in chunks of 2048 (inside a ``lax.map``, so memory stays bounded and each chunk
    iterates only its own slow cables). Eager calls are padded to one of a few sizes
    (``bucket_size``), so arrays of many lengths share a compiled program; the padding
    changes no bit of the answer. Works under ``jit`` and ``vmap``, and is
    differentiable in ``x, z, L`` and every ``Cable`` field through one
    implicit-function ``custom_jvp`` on the root of (15.8).

    The root psi of (15.8) is found from the normalised geometry ``x_m = x/L``,
    ``z_m = z/L`` and ``eps = w L / (2 EA)`` (15.7); ``(Fx, Fz)`` then follow from
    (15.4), (15.7) and (15.9).

    Arguments:
        x, z, L: end position and unstrained length, m.
        cable: ``Cable`` (mu, E, A, g).
        method: ``"secant"`` (the chapter's choice) or ``"newton"``.
        basis: ``"power"`` (a = 2.120, b = 0.413) or ``"acosh"`` (a = 1.666), the basis of
            the guess (15.14).
        tol: stopping tolerance on the psi update, relative to psi for the robust
            algorithm (absolute for ``algorithm="chapter"``), finite with
            ``0 < tol < 1``; default ``eps_machine**0.75`` of the input dtype (1.8e-12 in
            float64, 6.4e-6 in float32).
        max_iter: most root updates per cable (the chapter's j_max = 25).
        algorithm: ``"robust"`` (default: bracketed, never diverges, our guesses) or
            ``"chapter"`` (Algorithm 1 of Sect. 15.5 as printed, for comparison).
        fast: use the CPU-specific arithmetic (``jaxcable._fast``, default); ``False``
            computes the same in plain ``jax.numpy`` (equal to a few ulp; e.g. for an
            accelerator).
        options: all of the above as one ``jaxcable.Options`` (then leave the keyword
            options at their defaults).
        seabed: ``None`` (no seabed, the default), or a ``jaxcable.Seabed`` through the O
            end (the anchor): the line may rest on it, and the result is a
            ``SeabedSolution`` with the laid length and the anchor tension (see
            docs/mooring.md). A ``Cable`` in a fluid (``rho_fluid``) is solved with its
            net weight, which may be negative (a buoyant line).

    Inputs: numbers, NumPy/JAX arrays or (nested) lists of them, broadcasting together;
    integer inputs are promoted as NumPy does. The computation runs in the common
    floating dtype (float64 with ``jax_enable_x64``, else float32); float16, bfloat16 and
    complex inputs are refused. **Domain rule** (the one the CLI's row checks use, see
    ``broken_rule``): every input is finite in the working dtype, and ``x, L, mu, E,
    A, g`` are positive *normal* numbers there (``>= np.finfo(dtype).smallest_normal``;
    subnormals and 0 are invalid).

    Returns:
        ``Solution`` with ``Fx, Fz`` (tension at the (x, z) end, N), ``Fz_O``,
        ``psi``, ``chi``, ``iterations``, ``converged`` and ``status``. Invalid lanes
        (traced input that breaks the domain rule) hold NaN with
        ``status == Status.INVALID_INPUT``; lanes whose answer (or the strain parameter
        eps) is not a finite number of the dtype, or whose ``Fx`` would round to 0, hold
        NaN with ``Status.OVERFLOW``; ``NOT_CONVERGED`` lanes hold the last iterate. Other
        lanes are unaffected.

    Raises:
        ValueError: for an unknown option, a ``tol`` outside ``0 < tol < 1``, or (eager
            calls only) for an input that breaks the domain rule, naming the argument.
        TypeError: for ``cable`` not a ``Cable``, an input of an unsupported dtype,
            or an unknown argument (MoorPy's ``XF=``, ``EA=``, ... get jaxcable's names).

    float32 domain (x64 off, or float32 inputs): every cable converges, with ``(Fx, Fz)``
    within about 1e-5 of the tension (relative to ``max(T, T_O)``; typically 1e-7) of a
    float64 solve of the same inputs, over ``x/L >= 1e-6`` (down to vertical chords, chord
    == L included), chord/L from 1e-4 to ``1 + 3e-4``, ``1e-14 <= eps <= 1``, w from 1e-4
    to 3e3 N/m and L from 1 mm to 2 km (tested). Outside it float32 loses digits first
    for ``x/L`` below 1e-6 with ``eps`` below 1e-14 and for very soft cables (eps above
    about 1e6); lanes whose answer leaves the float32 range say ``OVERFLOW``; use float64
    there.

    Note:
        As ``x -> 0`` the cable hangs vertically: ``Fx -> 0`` like ``w x / (2 (eps + psi))``
        and psi grows like ``log(1/x)``; the solve stays accurate down to ``x/L ~ 1e-100``
        (tested), but ``x = 0`` itself is outside the model (15.2) and reported as invalid.

    Examples:
        The README's cable: a 4 mm steel rope, the far end 5 m across and 2 m down, 8 m
        long. ``(Fx, Fz)`` is the tension at that end, in N:

        >>> import jaxcable
        >>> steel = jaxcable.Cable(mu=0.079, E=100e9, A=1.2566e-5)
        >>> sol = jaxcable.solve(5.0, -2.0, 8.0, steel)
        >>> print(f"Fx = {sol.Fx:.4f} N, Fz = {sol.Fz:.4f} N ({jaxcable.status_word(sol.status)})")
        Fx = 1.1461 N, Fz = 2.2704 N (ok)

        Arrays broadcast: three end positions in one call.

        >>> import jax.numpy as jnp
        >>> import numpy as np
        >>> sols = jaxcable.solve(jnp.array([4.0, 5.0, 6.0]), -2.0, 8.0, steel)
        >>> print(np.asarray(sols.Fx, float).round(4))
        [0.7311 1.1461 1.8317]

        Invalid input raises when the call is eager:

        >>> jaxcable.solve(-1.0, -2.0, 8.0, steel)
        Traceback (most recent call last):
        ...
        ValueError: solve: x ...
    """
    opts = options_of(
        "solve",
        options,
        method=method,
        basis=basis,
        tol=tol,
        max_iter=max_iter,
        algorithm=algorithm,
        fast=fast,
    )
    if seabed is not None or not is_dry(cable):  # mooring lines: docs/mooring.md
        from ._seabed import solve_mooring

        return solve_mooring(
            x, z, L, cable, seabed, opts.method, opts.basis, opts.tol, opts.max_iter, opts.algorithm
        )
    check_cable("solve", cable)
    inputs = CableInputs.prepare("solve", x, z, L, cable)
    return in_buckets(solve_inputs, inputs, opts, small=solve_inputs_small)


#: Eager calls of at most this many lanes are all padded to it and run the ``small`` kernel
#: of ``in_buckets`` (``solve_inputs_small``): their time is mostly compilation, which
#: hardly grows with the lanes, so one program serves every small shape of a session.
SMALL = 256
#: Sizes up to the in-graph chunk that eager calls are padded to (then multiples of it).
BUCKETS = (SMALL, 1024, CHUNK)


def bucket_size(n: int) -> int:
    """The padded size of an eager call on ``n`` cables: the first of ``BUCKETS`` that holds
    them, else a multiple ``m CHUNK`` with ``m`` rounded up to ``2^j`` times 1, 5/4, 3/2 or
    7/4 (at most a quarter of padding), so that a session compiles a handful of programs
    instead of one per array length."""
    for size in BUCKETS:
        if n <= size:
            return size
    rows = -(-n // CHUNK)
    step = max(1, 2 ** (rows.bit_length() - 3))  # eighths of the leading power of two
    return -(-rows // step) * step * CHUNK


def is_eager(inputs) -> bool:
    """Whether every leaf of ``inputs`` (a pytree) is a concrete value: an eager call, not
    one under ``jit``, ``vmap`` or ``grad``."""
    leaves = jax.tree.leaves(inputs)
    return bool(leaves) and all(is_concrete(leaf) for leaf in leaves)


def on_host(tree, like):
    """The leaves of ``tree`` (an eager call's material or seabed, whose fields may be
    scalars) broadcast to the shape of the array ``like`` as NumPy arrays of its dtype, for
    ``in_buckets``."""
    shape, dtype = np.shape(like), like.dtype
    return jax.tree.map(lambda v: np.broadcast_to(np.asarray(v, dtype), shape), tree)


def in_buckets(kernel, inputs, opts, small=None, pad_scalars=True, shape=None, inline=False):
    """``kernel(inputs, opts)`` for an eager call, its lanes padded to ``bucket_size`` by
    repeating the last cable (the padding rule of the batch pipeline) and cut back.

    ``inputs`` is a pytree of arrays of one shape (``CableInputs``, or another input
    layer's prepared inputs), or, where ``shape`` is given, of arrays whose shapes start
    with ``shape`` (e.g. points ``(..., 3)`` beside lengths ``(...)``); every output has
    that shape, possibly followed by axes of its own. Each cable's bits do not depend on
    the other lanes of the call (tests/test_lanes.py), so the answer is the unpadded one.
    Traced calls (``jit``, ``vmap``, ``grad``) have static shapes and call ``kernel`` as
    they are. ``small``, if
    given, is the same function compiled for calls padded to at most ``SMALL`` lanes
    (``_fast.lean_jit``: less compilation; the solve's bits). ``pad_scalars=False`` runs
    scalar inputs as they are: for kernels whose scalar program (without the lane
    machinery of arrays) compiles in much less time than the padded one. ``inline=True``
    runs a traced call as the kernel's Python function (``kernel.__wrapped__``, of a
    ``jax.jit`` kernel) in the caller's trace, as code that was never compiled on its own.
    """
    if not is_eager(inputs):
        return (kernel.__wrapped__ if inline else kernel)(inputs, opts)
    leaves = jax.tree.leaves(inputs)
    if shape is None:
        shape = np.shape(leaves[0])
        uniform = all(np.shape(leaf) == shape for leaf in leaves)
    else:
        shape = tuple(shape)
        uniform = all(np.shape(leaf)[: len(shape)] == shape for leaf in leaves)
    if not uniform:
        return kernel(inputs, opts)
    n = int(np.prod(shape))
    size = bucket_size(n)
    if small is not None and 0 < size <= SMALL:
        kernel = small
    if n == 0 or (size == n and len(shape) == 1) or (shape == () and not pad_scalars):
        return kernel(inputs, opts)

    def pad(a):
        a = np.reshape(a, (n, *np.shape(a)[len(shape) :]))
        return np.pad(a, [(0, size - n)] + [(0, 0)] * (a.ndim - 1), mode="edge")

    # On the host: padding and cutting in JAX would compile two programs per length.
    padded = jax.tree.map(pad, inputs)
    out = kernel(padded, opts)

    def cut(a):
        a = np.asarray(a)
        # device_put, not jnp.asarray: the latter compiles a copy per shape and dtype.
        return jax.device_put(a[:n].reshape(shape + a.shape[1:]))

    return jax.tree.map(cut, out)


def _solve_inputs(inputs: CableInputs, opts: Options) -> Solution:
    """``solve`` of prepared inputs (``CableInputs.prepare``) and ``Options``: the input
    layer's cable through the psi problem (``_psi.root_psi``) to its forces."""
    # Always compiled, so eager calls, jit, vmap and the CLI give the same bits (XLA's
    # fused code and op-by-op dispatch differ in the last ulp).
    valid = inputs.valid
    a = inputs.sanitized()
    w, eps, x_m, z_m, rm1 = a.w, a.eps, a.x_m, a.z_m, a.rm1
    psi, iterations, status = root_psi((x_m, z_m, eps, rm1), opts)
    Fx, Fz = forces_from_psi(psi, a.x, a.z, a.L, w, eps, rm1)
    chi = _chi(psi, x_m, z_m, eps, kernels(opts.fast))
    Fz_O = Fz - w * a.L
    # A root is an answer only if the forces are finite numbers and Fx > 0 (15.2):
    # otherwise the dtype's range was left (overflow, or Fx underflowing to 0). chi is
    # left out, so that callers reading only the forces do not compute it.
    finite = jnp.isfinite(Fz) & jnp.isfinite(Fz_O) & jnp.isfinite(psi)
    representable = finite & (Fx > 0) & (Fx < np.inf)
    # The strain parameter itself overflowing (w L >> EA) leaves no root to find.
    overflow = ~(representable | (status != Status.OK)) | ~jnp.isfinite(eps)
    status = jnp.where(
        valid, jnp.where(overflow, Status.OVERFLOW, status), Status.INVALID_INPUT
    ).astype(jnp.int8)
    keep = valid & (representable | (status != Status.OVERFLOW))

    def out(value):
        return jnp.where(keep, value, jnp.nan)

    return Solution(
        Fx=out(Fx),
        Fz=out(Fz),
        Fz_O=out(Fz_O),
        psi=out(psi),
        chi=out(chi),
        iterations=iterations,
        status=status,
    )


#: ``solve`` of prepared inputs (``_solve_inputs``), compiled.
solve_inputs = jax.jit(_solve_inputs, static_argnums=(1,))
#: The same for small eager calls (``in_buckets``): built with ``_fast.lean_jit``.
solve_inputs_small = lean_jit(_solve_inputs, static_argnums=(1,))


def _chi(psi, x_m, z_m, eps, ops: Kernels):
    """chi of eq. (15.9), ``atanh(v)``, by one ``log1p``.

    ``|v| <= 1/2``: ``atanh(v) = log1p(2|v| / (1 - |v|)) / 2``. ``|v| > 1/2``:
    ``|chi| = log((1 + |v|) / u)`` with ``u = sech(chi) = x_m sinh(psi) / (eps + psi)``
    (15.7), which stays accurate as ``|v| -> 1``, written ``log(A) - psi`` with
    ``A = (1 + |v|)(eps + psi) / (x_m (1 - exp(-2 psi)) / 2)`` (no overflow for large psi)
    and ``log(A)`` from the same call (``ops.log1p_or_log``).
    """
    # 1 - exp(-2 psi) = tanh(psi) (1 + exp(-2 psi)): no expm1, which XLA calls as a
    # scalar function (the fused loop would not vectorise); forces_from_psi shares both.
    tanh_psi = jnp.tanh(psi)
    one_minus_e2 = tanh_psi * (1.0 + jnp.exp(-2.0 * psi))
    # |v| = n / d with n = |z_m| tanh(psi), d = eps + tanh(psi), so that one division
    # serves both branches (XLA stores each division's result).
    d = eps + tanh_psi
    n = jnp.abs(z_m) * tanh_psi
    near_one = n > 0.5 * d
    quotient = jnp.where(near_one, (d + n) * (eps + psi), 2.0 * n) / jnp.where(
        near_one, 0.5 * one_minus_e2 * x_m * d, d - n
    )
    log_arg, far_offset = ops.log1p_or_log(~near_one, quotient, quotient)
    far = log_arg + far_offset - psi
    return jnp.sign(z_m) * jnp.where(near_one, far, 0.5 * log_arg)
