"""``solve_batched``: huge batches from host memory, chunked and sharded over devices.

``jaxcable.solve`` on one array keeps every intermediate of the root loop alive for the
whole batch, and ``vmap`` of a ``while_loop`` runs each lane until the slowest lane of
the array is done. ``solve_batched`` bounds both by handing the batch to the package's
host pipeline (``jaxcable._pipeline``): chunks of at most ``chunk_size`` cables, each
padded to one of a few widths by repeating its last cable, sharded over a 1-D mesh of
this process's devices, the next chunk launched before the previous one is copied back.
On CPU, start Python with ``XLA_FLAGS=--xla_force_host_platform_device_count=<cores>``
to get one device per core.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from functools import lru_cache
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh
from jax.typing import ArrayLike

from ._cable import FIELDS, Cable
from ._inputs import as_input as _as_input
from ._options import Options
from ._pipeline import BATCH_AXIS, SOLUTION_FIELDS, Pipeline, batch_mesh, check_mesh
from ._solution import Solution, Status, solution_of_fields
from ._solve import check_cable, check_options, friendly_arguments, prepare_inputs

_NAMES = ("x", "z", "L", *FIELDS)
# A plain int: comparing the status array with an int is cheaper than with the IntEnum.
_INVALID = int(Status.INVALID_INPUT)


@lru_cache(maxsize=256)
def _common_dtype(kinds: tuple, x64: bool) -> np.dtype:
    # solve()'s dtype rule, jnp.result_type (slow per call), cached on the input
    # kinds: a dtype, or the Python type of a weakly typed scalar. x64 is in the key
    # because the rule depends on jax_enable_x64.
    return np.dtype(jnp.result_type(*kinds, float))


def _dtype_kind(value: Any, host: np.ndarray) -> Any:
    # Python scalars are weakly typed (np.asarray would make a Python float a float64 and
    # promote float32 inputs); lists and tuples count as their arrays. The exact type is
    # tested because np.float64 subclasses float but is strongly typed. A weakly typed
    # jax.Array (jnp.asarray(9.81)) promotes like the Python scalar of its kind.
    if type(value) in (bool, int, float, complex):
        return type(value)
    if getattr(value, "weak_type", False):
        return {"b": bool, "i": int, "u": int, "f": float, "c": complex}[host.dtype.kind]
    return host.dtype


@friendly_arguments
def solve_batched(
    x: ArrayLike,
    z: ArrayLike,
    L: ArrayLike,
    cable: Cable,
    *,
    chunk_size: int = 65_536,
    devices: Sequence[jax.Device] | None = None,
    mesh: Mesh | None = None,
    **solve_opts: Any,
) -> Solution:
    """``jaxcable.solve`` over a large batch, chunked and sharded over devices.

    Computes exactly what ``solve(x, z, L, cable, **solve_opts)`` computes (same formulas,
    same per-cable results; eq. 15.8 solved per cable, forces by 15.4), but

    * in chunks of at most ``chunk_size`` cables (the host pipeline's chunks: one
      compiled call each), the last one padded by repeating its last cable to the next of a
      few widths (powers of two up to ``chunk_size / 8``, then multiples of it), so the
      working memory is that of one chunk whatever the batch size and a handful of
      programs serve every batch size;
    * with each chunk split over a 1-D mesh of this process's devices (``mesh``, or one
      built from ``devices``, default ``jax.local_devices()``) and solved with
      ``jax.shard_map``: each device iterates only until its own shard has converged.

    Under multi-controller JAX (``jax.distributed.initialize``, one process per host or
    GPU), call it in every process with that process's own rows: the inputs are
    process-local host data, each process solves them on its own devices and gets its own
    results back (no gather, no communication). Gather the results yourself if one
    process needs them all (e.g. ``jax.experimental.multihost_utils.process_allgather``).

    Each call adds a little host work beyond the solve (checks, chunking, copying the
    results into host arrays): a loop over batches of a few thousand cables that stay on the device
    is better served by ``jax.jit(solve)``.

    Arguments:
        x, z, L: end position (m, z up) and unstrained length (m); any shapes that
            broadcast with each other and with the ``cable`` fields.
        cable: ``Cable``; fields may be scalars or arrays.
        chunk_size: most cables per compiled call (widths are rounded up to a multiple of
            the number of devices).
        devices: devices of this process for the mesh when ``mesh`` is not given.
        mesh: a 1-D mesh of this process's devices whose axis is named ``"batch"``.
        **solve_opts: ``method``, ``basis``, ``tol``, ``max_iter``, ``algorithm`` of
            ``jaxcable.solve``.

    Returns:
        ``Solution`` of NumPy arrays in host memory (``numpy.ndarray`` fields, not
        ``jax.Array``), in the broadcast shape of the inputs, dtype following the inputs as
        in ``jaxcable.solve``.

    Raises:
        TypeError: for an option name that ``jaxcable.solve`` does not take.
        ValueError: for an unknown option value, a bad ``chunk_size``, a mesh that is not
            1-D over ``"batch"`` or holds devices of another process, or an input
            value that ``jaxcable.solve`` would reject eagerly.

    Examples:
        The same numbers as ``jaxcable.solve``, here in chunks of 3 cables:

        >>> import jax.numpy as jnp
        >>> import numpy as np
        >>> import jaxcable
        >>> steel = jaxcable.Cable(mu=0.079, E=100e9, A=1.2566e-5)
        >>> x = jnp.array([4.0, 5.0, 6.0, 4.0, 5.0, 6.0])
        >>> sol = jaxcable.solve_batched(x, -2.0, 8.0, steel, chunk_size=3)
        >>> print(np.asarray(sol.Fx, float).round(4), type(sol.Fx).__name__)
        [0.7311 1.1461 1.8317 0.7311 1.1461 1.8317] ndarray
    """
    unknown = set(solve_opts) - set(Options.names())
    if unknown:
        raise TypeError(f"solve_batched: unexpected options {sorted(unknown)}")
    # solve()'s options with their defaults filled in: equal options share a compilation.
    options = Options(**solve_opts)
    check_options(options.method, options.basis, options.algorithm, options.max_iter, options.tol)
    check_cable("solve_batched", cable)
    if not (isinstance(chunk_size, int) and chunk_size >= 1):
        raise ValueError(f"solve_batched: chunk_size must be a positive int, got {chunk_size!r}")
    if mesh is None:
        mesh = batch_mesh(devices)
    check_mesh("solve_batched", mesh)

    values = tuple(
        _as_input("solve_batched", k, v)
        for k, v in zip(_NAMES, (x, z, L, cable.mu, cable.E, cable.A, cable.g), strict=True)
    )
    host = [np.asarray(v) for v in values]
    # np.broadcast, not np.broadcast_shapes: the same rule, in C.
    shape = np.broadcast(*host).shape
    kinds = tuple(_dtype_kind(v, h) for v, h in zip(values, host, strict=True))
    dtype = _common_dtype(kinds, bool(jax.config.jax_enable_x64))
    n = math.prod(shape)
    # A one-cable batch is sharded like any other: the outputs need a batch axis.
    scalar = tuple(h.size == 1 and n > 1 for h in host)
    # Views, no copies. Scalar fields stay one number, replicated by the kernel's
    # in_shardings (not padded, not copied per chunk).
    flat = [
        h.reshape(-1)[0] if s else (h if h.shape == shape else np.broadcast_to(h, shape)).ravel()
        for h, s in zip(host, scalar, strict=True)
    ]
    fields = SOLUTION_FIELDS
    pipeline = Pipeline(mesh, tuple(options.as_dict().items()), dtype, scalar, fields, chunk_size)
    out = {k: np.empty(n, dtype) for k in fields}
    out["iterations"] = np.empty(n, np.int32)
    out["status"] = np.empty(n, np.int8)
    blocks = (
        (start, chunk)
        for start, chunk in zip(range(0, n, chunk_size), pipeline.chunks(flat, n), strict=False)
    )
    for start, *results in pipeline.run(blocks):
        for k, r in zip(fields, results, strict=True):
            out[k][start : start + r.shape[0]] = r
    bad = np.flatnonzero(out["status"] == _INVALID)
    if bad.size:
        # The jitted solve flagged invalid lanes; let solve()'s own eager checks name the
        # argument and value of the first one (no separate validation pass is needed).
        i = int(bad[0])
        try:
            lane = {k: f if s else f[i] for k, f, s in zip(_NAMES, flat, scalar, strict=True)}
            prepare_inputs("solve_batched", **lane)
        except ValueError as err:
            where = np.unravel_index(i, shape) if shape else ()
            raise ValueError(f"{err} (at index {tuple(int(j) for j in where)})") from None
    return solution_of_fields({k: v.reshape(shape) for k, v in out.items()})


__all__ = ["BATCH_AXIS", "batch_mesh", "solve_batched"]
