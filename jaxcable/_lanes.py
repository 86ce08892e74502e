"""The lane strategy of the root engine: regrouping, compaction and in-graph chunks.

A ``while_loop`` over an array runs until its slowest lane stops and every pass costs the
whole array. ``over_groups`` gathers the lanes still to do into groups of a static size
(indices by ``first_true``, a prefix sum written as products with triangular matrices)
and scatters the results back; ``in_chunks`` runs a large array as a ``lax.map`` over
chunks of at most ``CHUNK`` cables, each of which stops at its own slowest cable. Each
lane's arithmetic is the same as without them, and so are its bits.
"""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

#: Lanes that need the ``while_loop`` are gathered ``1/GROUP`` of a 1-D array at a time.
GROUP = 16
#: Lanes of the second straight-line update are gathered ``1/SECOND_GROUP`` at a time.
SECOND_GROUP = 8
#: Arrays shorter than this iterate all their lanes together: regrouping costs more (in
#: compile time too) than it saves there. Chunks of a batch (over 1024 lanes) are regrouped.
GROUP_MIN = 1025


def groupable(y: jax.Array) -> bool:
    """Whether the lanes of ``y`` are regrouped (1-D arrays of at least ``GROUP_MIN``)."""
    return y.ndim == 1 and y.shape[0] >= GROUP_MIN


def _group_size(n: int, fraction: int) -> int:
    return -(-n // (fraction * LANES)) * LANES


def _gather(tree, index):
    return jax.tree.map(partial(jnp.take, indices=index, axis=0, mode="clip"), tree)


def _scatter(tree, index, values):
    return jax.tree.map(lambda a, b: a.at[index].set(b, mode="drop"), tree, values)


def over_groups(update, todo, state, lanes, fraction: int):
    """``update(valid, group, group_lanes)`` on the lanes ``todo`` of ``state`` (a pytree
    of 1-D arrays shaped like ``todo``),
    gathered ``len // fraction`` at a time (a static size) with their ``lanes`` (a pytree
    of arrays shaped like ``todo``), and scattered back; ``valid`` marks the slots that
    hold a lane (the others are padding, dropped). Passes run until every lane of ``todo``
    has been in a group (none when ``todo`` is empty). Each lane's arithmetic is the same
    as when ``update`` runs on the whole array, and so are its bits.
    """
    n = todo.shape[0]
    size = _group_size(n, fraction)

    def one_group(carry):
        s, todo = carry
        index = first_true(todo, size)
        group = update(index < n, _gather(s, index), _gather(lanes, index))
        return _scatter(s, index, group), todo.at[index].set(False, mode="drop")

    return jax.lax.while_loop(lambda c: jnp.any(c[1]), one_group, (state, todo))[0]


#: Row length of the blocked running count of ``first_true``.
_ROW = 64


def first_true(mask: jax.Array, size: int) -> jax.Array:
    """Indices of the first ``size`` true entries of the 1-D ``mask`` in order, padded with
    ``len(mask)``: ``jnp.nonzero(mask, size=size, fill_value=len(mask))[0]``.

    Each true entry is scattered to its slot, its running count minus one
    (``_running_count``). XLA on CPU evaluates ``nonzero``'s cumulative sum as a
    reduce-window, about four times slower, and a log-depth prefix sum as some forty
    small kernels, twice slower.
    """
    n = mask.shape[0]
    count = _running_count(mask.astype(jnp.float32)).astype(jnp.int32)
    slot = jnp.where(mask, count - 1, size)  # past the end: dropped
    index = jnp.full(size, n, jnp.int32)
    return index.at[slot].set(jnp.arange(n, dtype=jnp.int32), mode="drop")


def _running_count(ones: jax.Array) -> jax.Array:
    """Inclusive prefix sum of a 1-D float32 array of zeros and ones, exact below 2^24:
    products with triangular matrices of ones, within rows of ``_ROW`` and then, the same
    way, over the rows' totals."""
    n = ones.shape[0]
    exact = dict(precision=jax.lax.Precision.HIGHEST, preferred_element_type=jnp.float32)
    if n <= _ROW:
        return jnp.matmul(ones, np.triu(np.ones((n, n), np.float32)), **exact)
    rows = -(-n // _ROW)
    blocks = jnp.pad(ones, (0, rows * _ROW - n)).reshape(rows, _ROW)
    within = jnp.matmul(blocks, np.triu(np.ones((_ROW, _ROW), np.float32)), **exact)
    totals = within[:, -1]
    before = _running_count(totals) - totals
    return (within + before[:, None]).reshape(-1)[:n]


#: Cables per chunk when an array is solved in chunks: bounds the memory of the
#: intermediate arrays (the solve stores about a hundred of them) and keeps them in cache
#: (benchmarks/scaling.py compares chunk widths).
CHUNK = 2048
#: Chunk widths are a multiple of this, so every cable of a chunked array goes through
#: XLA's vector code (a remainder loop evaluates transcendentals differently): 16 float32
#: lanes, the float32 guess of float64 input (``narrowed_guess``) in 512-bit vectors.
LANES = 16


def in_chunks(loop, theta, pad):
    """``loop(theta)`` elementwise, over chunks of at most ``CHUNK`` cables for large arrays.

    One ``lax.map`` runs the chunks one after another inside the compiled call, so the
    loop state stays in cache and each chunk stops at its own slowest cable instead of
    the whole array's. Chunk widths are a multiple of ``LANES``, so all arrays larger
    than ``CHUNK`` give the same bits for a cable. Arrays up to ``CHUNK`` (and every
    ``vmap`` over scalars) run one loop unpadded: padding would multiply their cost.
    A cable's bits do not depend on the size or the other lanes of its batch (tested:
    ``tests/test_lanes.py``). ``theta`` is a tuple of arrays of one shape, ``pad`` one
    number per array: the padding lanes of the last chunk (a valid problem).
    """
    shape, n = theta[0].shape, theta[0].size
    if n <= CHUNK:
        # Materialised, as a chunk of the lax.map below is: otherwise XLA fuses their
        # producers into the loop's first step, which can round the guess differently.
        return loop(jax.lax.optimization_barrier(theta))
    rows = -(-n // CHUNK)
    width = -(-n // (rows * LANES)) * LANES
    chunks = tuple(
        jnp.pad(a.ravel(), (0, rows * width - n), constant_values=pad).reshape(rows, width)
        for a, pad in zip(theta, pad, strict=True)
    )
    out = jax.lax.map(loop, chunks)
    return tuple(a.reshape(-1)[:n].reshape(shape) for a in out)
