"""The lane strategy of ``jaxcable._lanes`` (compaction indices), and that a cable's bits
do not depend on the size or the other lanes of its batch."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import jaxcable
from jaxcable._lanes import CHUNK, first_true

FIRST_TRUE = jax.jit(first_true, static_argnums=1)


@settings(max_examples=40, deadline=None)
@given(
    st.lists(st.booleans(), min_size=1, max_size=300),
    st.integers(min_value=1, max_value=64),
)
def testfirst_true_is_nonzero_with_a_static_size(mask, size):
    mask = np.array(mask)
    index = np.asarray(FIRST_TRUE(mask, size))
    np.testing.assert_array_equal(index, _nonzero_padded(mask, size))


def _nonzero_padded(mask, size):
    """The first ``size`` indices of ``mask``'s true entries, padded with ``len(mask)``."""
    expected = np.full(size, len(mask))
    hits = np.nonzero(mask)[0][:size]
    expected[: len(hits)] = hits
    return expected


@pytest.mark.parametrize("n", [64, 2048, 4097, 70_000])
def testfirst_true_on_long_masks(n):
    """Rows of 64, then rows of rows: two and three levels of the blocked running count,
    and counts beyond one block's products."""
    rng = np.random.default_rng(n)
    for density, size in ((0.02, n // 8), (0.5, n), (1.0, n // 2)):
        mask = rng.random(n) < density
        index = np.asarray(FIRST_TRUE(jnp.asarray(mask), size))
        np.testing.assert_array_equal(index, _nonzero_padded(mask, size))


@pytest.mark.slow
def test_a_cables_bits_do_not_depend_on_its_batch():
    """The same cables solved in one chunked batch (> CHUNK), in a short batch and in a
    regrouped one of other cables in another order give identical bits per cable."""
    sets = jaxcable.testsets.all_sets(240, seed=5)
    pool = {
        k: np.concatenate([getattr(s, k) for s in sets.values()])
        for k in sets["chapter"]._fields[1:]
    }
    n = len(pool["x"])
    assert n > CHUNK
    order = np.random.default_rng(0).permutation(n)

    def solve(index):
        p = {k: jnp.asarray(v[index]) for k, v in pool.items()}
        sol = jaxcable.solve(
            p["x"], p["z"], p["L"], jaxcable.Cable(p["mu"], p["E"], p["A"], p["g"])
        )
        return {
            f: np.asarray(getattr(sol, f))
            for f in ("Fx", "Fz", "psi", "chi", "iterations", "status")
        }

    whole = solve(order)
    for index in (order[:7], order[::-7][:300]):
        part = solve(index)
        position = np.argsort(order)[index]  # each cable's slot in the whole batch
        for field, values in part.items():
            np.testing.assert_array_equal(
                values.view(np.uint8), whole[field][position].view(np.uint8), err_msg=field
            )


@pytest.mark.slow
def test_float32_bits_do_not_depend_on_the_chunking():
    """float32 cables whose guess is already converged (no update) have the same bits in a
    batch of one chunk and in a batch run as a ``lax.map`` over chunks (the guess was
    rounded differently when XLA fused the inputs' producers into it)."""
    s = jaxcable.testsets.paper_set(1331, seed=0)
    x, z, L = (np.asarray(a, np.float32) for a in (s.x, s.z, s.L))
    cable = jaxcable.Cable(*(np.float32(np.ravel(v)[0]) for v in (s.mu, s.E, s.A, s.g)))
    one = jaxcable.solve(x, z, L, cable)  # one chunk
    extra = 2 * CHUNK - x.size  # the last cable repeated: a batch of two chunks

    def longer(a):
        return np.concatenate([a, np.full(extra, a[-1])])

    two = jaxcable.solve(longer(x), longer(z), longer(L), cable)
    assert int(np.sum(np.asarray(one.iterations) == 0)) > 0  # the case at stake
    for field in ("Fx", "Fz", "psi", "chi", "iterations", "status"):
        a, b = np.asarray(getattr(one, field)), np.asarray(getattr(two, field))[: x.size]
        np.testing.assert_array_equal(a.view(np.uint8), b.view(np.uint8), err_msg=field)
