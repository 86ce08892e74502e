"""The host batch pipeline: every batch solved from host memory goes through here.

``solve_batched`` and the command line's table solver (and anything else that streams
cables from host memory) hand this module blocks of rows; it

* cuts them into **chunks**: a chunk is the set of rows solved by one compiled call, at
  most ``chunk_size`` rows (the only meaning of "chunk" on the host side);
* pads each chunk to its **width** (``chunk_width``): a full chunk is ``chunk_size`` wide,
  a shorter one (the last of a batch, or a batch shorter than a chunk) is padded to the
  next bucket, 256 rows (the small bucket of eager ``solve`` calls) or a power of two up to
  an eighth of a chunk, then a multiple of an eighth of a chunk, so a stream of any length
  compiles a handful of programs, and every small table shares one;
* pads with **one rule** (``padded``): the chunk's last row is repeated. A copy of a row
  of the chunk converges exactly as that row does, so padding never makes the slowest
  lane of the chunk slower (a stand-in cable or NaN rows could), and the padding is
  sliced off before anything is returned;
* shards each chunk over a 1-D mesh of this process's devices (``jax.shard_map``: each
  device runs its own root loop on its own shard) and launches the next chunk before the
  results of the previous one are copied back (dispatch is asynchronous), so host work
  and device work overlap.

The per-cable results of ``jaxcable.solve`` do not depend on the batch around a cable, so
the chunk size and the padding change no bit of the results.

Under multi-controller JAX (``jax.distributed``) a pipeline is process-local: its mesh
holds only ``jax.local_devices()``, its input rows are the process's own, and its results
stay in that process.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from functools import lru_cache
from typing import Any

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from ._cable import Cable
from ._seabed import Seabed
from ._solve import SMALL, solve

#: Name of the batch axis of the meshes built here.
BATCH_AXIS = "batch"

#: Fields of ``Solution`` (or its properties) a kernel can return, in host dtype order.
SOLUTION_FIELDS = ("Fx", "Fz", "Fz_O", "psi", "chi", "iterations", "status")


def batch_mesh(devices: Sequence[jax.Device] | None = None) -> Mesh:
    """A 1-D ``jax.sharding.Mesh`` named ``"batch"`` over ``devices`` (default: this
    process's devices of the default backend, ``jax.local_devices()``; the same as
    ``jax.devices()`` in a single-process program).

    Examples:
        >>> import jax
        >>> from jaxcable._pipeline import batch_mesh
        >>> mesh = batch_mesh(jax.devices()[:1])
        >>> mesh.axis_names, mesh.devices.size
        (('batch',), 1)
    """
    devices = tuple(jax.local_devices() if devices is None else devices)
    if not devices:
        raise ValueError("batch_mesh: need at least one device")
    return _mesh_over(devices)


@lru_cache(maxsize=32)
def _mesh_over(devices: tuple[jax.Device, ...]) -> Mesh:
    # Cached: equal device lists give the same Mesh, hence the same cached kernel.
    return Mesh(np.array(devices), (BATCH_AXIS,))


def check_mesh(caller: str, mesh: Mesh) -> None:
    """ValueError unless ``mesh`` is 1-D over axis ``"batch"`` and holds only devices of
    this process (the pipeline takes process-local rows)."""
    if mesh.axis_names != (BATCH_AXIS,):
        raise ValueError(f"{caller}: mesh must be 1-D with axis {BATCH_AXIS!r}")
    here = jax.process_index()
    if any(d.process_index != here for d in mesh.devices.flat):
        raise ValueError(
            f"{caller}: mesh has devices of other processes; each process solves its own "
            "rows on its own devices (build the mesh from jax.local_devices())"
        )


def chunk_width(rows: int, chunk_size: int, n_dev: int = 1) -> int:
    """Width a chunk of ``rows`` rows (1 <= rows <= chunk_size) is padded to: the
    smallest bucket >= ``rows``, the buckets being ``SMALL`` (256, as eager ``solve``
    calls; every shorter chunk shares its program), then the powers of two below an
    eighth of ``chunk_size``, then the multiples of an eighth of ``chunk_size`` up to
    ``chunk_size``; at most ``chunk_size``, rounded up to a multiple of ``n_dev``.

    Examples:
        >>> from jaxcable._pipeline import chunk_width
        >>> [chunk_width(r, 65_536) for r in (1, 256, 257, 1000, 8192, 8193, 65_536)]
        [256, 256, 512, 1024, 8192, 16384, 65536]
        >>> [chunk_width(r, 64) for r in (1, 3, 64)]
        [64, 64, 64]
    """
    if not 1 <= rows <= chunk_size:
        raise ValueError(f"chunk_width: need 1 <= rows <= chunk_size, got {rows}, {chunk_size}")
    eighth = -(-chunk_size // 8)
    if rows <= SMALL:
        width = SMALL
    elif rows < eighth:
        width = min(1 << (rows - 1).bit_length(), eighth)
    else:
        width = -(-rows // eighth) * eighth
    width = min(width, chunk_size)
    return -(-width // n_dev) * n_dev


def padded(values: np.ndarray, width: int) -> np.ndarray:
    """``values`` (1-D, at least one row) padded to ``width`` rows by repeating its last
    row: the package's one padding rule (see the module docstring)."""
    if values.shape[0] == width:
        return values
    return np.pad(values, (0, width - values.shape[0]), mode="edge")


@lru_cache(maxsize=64)
def kernel(mesh: Mesh, options: tuple, scalar: tuple[bool, ...], fields: tuple[str, ...]):
    """The jitted, sharded solve of one chunk: inputs ``x, z, L, mu, E, A, g`` and, for
    mooring lines, ``friction, depth`` of a seabed (each a sharded 1-D array, or one
    replicated number where ``scalar`` says so), outputs the
    ``fields`` of the ``Solution`` (attributes or properties such as ``T``), sharded.
    Cached on its arguments, so equal options and meshes share the compilation."""
    kwargs = dict(options)
    specs = tuple(PartitionSpec() if s else PartitionSpec(BATCH_AXIS) for s in scalar)

    def local(x, z, L, mu, E, A, g, *seabed):
        # One device's shard: its own while_loop, elementwise, no communication.
        # Two more inputs (friction, depth): mooring lines on a seabed (SeabedSolution).
        extra = {"seabed": Seabed(*seabed)} if seabed else {}
        sol = solve(x, z, L, Cable(mu=mu, E=E, A=A, g=g), **kwargs, **extra)
        return tuple(getattr(sol, f) for f in fields)

    # check_vma=False: the loop's fresh carries (e.g. zero iteration counts) are not
    # marked device-varying; every value here is per-lane, so nothing is replicated.
    sharded = jax.shard_map(
        local, mesh=mesh, in_specs=specs, out_specs=PartitionSpec(BATCH_AXIS), check_vma=False
    )
    # in_shardings place host (NumPy) chunks straight onto their devices.
    return jax.jit(sharded, in_shardings=tuple(NamedSharding(mesh, p) for p in specs))


#: Compiled chunk kernels by (mesh, options, scalar, fields, width, dtype), oldest first.
_EXECUTABLES: dict[tuple, Callable] = {}
_MAX_EXECUTABLES = 256


class Pipeline:
    """Solve blocks of host rows chunk by chunk (see the module docstring).

    Arguments:
        mesh: 1-D mesh of this process's devices (``batch_mesh``).
        options: ``solve``'s options as a sorted tuple of ``(name, value)`` pairs.
        dtype: the working dtype; inputs are cast to it.
        scalar: per input (``x, z, L, mu, E, A, g``), True where it is one number for the
            whole batch (replicated, not padded).
        fields: the ``Solution`` fields returned, in order.
        chunk_size: most rows per compiled call.
        program: optional kernel builder for streams that are not ``solve``'s:
            ``program(mesh, scalar)`` returns the jitted, sharded function of one chunk
            (inputs in the order of ``scalar``, outputs one array per field, sharded along
            their first axis). It must be hashable by value (e.g. the result of an
            ``lru_cache``'d factory): compiled programs are cached on it. Replicated inputs
            of such a program may be arrays of any shape (a robot's fields); default
            ``None``, ``kernel(mesh, options, scalar, fields)``.

    Attributes:
        compile_seconds: wall time spent compiling so far.
    """

    def __init__(
        self,
        mesh: Mesh,
        options: tuple,
        dtype: Any,
        scalar: tuple[bool, ...],
        fields: tuple[str, ...],
        chunk_size: int,
        program: Callable[[Mesh, tuple[bool, ...]], Callable] | None = None,
    ):
        if not (isinstance(chunk_size, int) and chunk_size >= 1):
            raise ValueError(f"chunk_size must be a positive int, got {chunk_size!r}")
        self.mesh = mesh
        self.dtype = np.dtype(dtype)
        self.scalar = scalar
        self.fields = fields
        self.chunk_size = chunk_size
        self.n_dev = mesh.devices.size
        self._key = (mesh, options, scalar, fields)
        self._program = program
        self.compile_seconds = 0.0

    def _build(self) -> Callable:
        if self._program is None:
            return kernel(*self._key)
        return self._program(self.mesh, self.scalar)

    def _executable(self, width: int, shapes: tuple | None = None) -> Callable:
        # shapes: the replicated inputs' shapes (numbers, shape (), unless a program says).
        shapes = tuple(() for s in self.scalar if s) if shapes is None else shapes
        key = (*self._key, self._program, shapes, width, self.dtype)
        fn = _EXECUTABLES.get(key)
        if fn is None:
            start = time.perf_counter()
            rep = iter(shapes)
            specs = [
                jax.ShapeDtypeStruct(next(rep) if s else (width,), self.dtype) for s in self.scalar
            ]
            fn = self._stored(specs) or self._build().lower(*specs).compile()
            self.compile_seconds += time.perf_counter() - start
            if len(_EXECUTABLES) >= _MAX_EXECUTABLES:
                _EXECUTABLES.pop(next(iter(_EXECUTABLES)))
            _EXECUTABLES[key] = fn
        return fn

    def _stored(self, specs) -> Callable | None:
        # solve's own kernels on one device, while the cache is on: from the store of
        # exported programs (jaxcable._cache), untraced in later processes.
        if self._program is not None or self.n_dev != 1:
            return None
        from ._cache import stored_program

        mesh, options, scalar, fields = self._key
        static = repr((mesh.axis_names, mesh.devices.shape, options, scalar, fields))
        return stored_program("chunk", self._build, specs, static=static)

    def prepare(self, rows: int) -> None:
        """Compile (or load) the program for a chunk of ``rows`` rows now."""
        self._executable(chunk_width(rows, self.chunk_size, self.n_dev))

    def _launch(self, columns: Sequence[np.ndarray]):
        rows = next(c.shape[0] for c, s in zip(columns, self.scalar, strict=True) if not s)
        width = chunk_width(rows, self.chunk_size, self.n_dev)
        args = [
            np.asarray(c, self.dtype) if s else padded(np.asarray(c, self.dtype), width)
            for c, s in zip(columns, self.scalar, strict=True)
        ]
        shapes = tuple(a.shape for a, s in zip(args, self.scalar, strict=True) if s)
        return rows, self._executable(width, shapes)(*args)

    def chunks(self, columns: Sequence[np.ndarray], n: int) -> Iterator[list[np.ndarray]]:
        """``columns`` (1-D arrays of ``n`` rows, or numbers where ``scalar``) cut into
        chunks of at most ``chunk_size`` rows (views)."""
        for start in range(0, n, self.chunk_size):
            stop = min(start + self.chunk_size, n)
            yield [c if s else c[start:stop] for c, s in zip(columns, self.scalar, strict=True)]

    def run(self, blocks: Iterable[tuple[Any, Sequence[np.ndarray]]]) -> Iterator[tuple[Any, ...]]:
        """For each ``(tag, columns)`` of ``blocks`` (one chunk each: at most
        ``chunk_size`` rows), yield ``(tag, *fields)`` as NumPy arrays of the block's
        rows, in order. The next block is read and launched before the previous one's
        results are copied back."""
        pending = None
        for tag, columns in blocks:
            launched = (tag, *self._launch(columns))
            if pending is not None:
                yield self._finish(*pending)
            pending = launched
        if pending is not None:
            yield self._finish(*pending)

    @staticmethod
    def _finish(tag, rows, outputs):
        return (tag, *(np.asarray(o)[:rows] for o in outputs))


__all__ = ["BATCH_AXIS", "Pipeline", "batch_mesh", "check_mesh", "chunk_width", "padded"]
