"""The host pipeline's written rules: chunk widths, the one padding rule, process-local
meshes (no compilation here; solve_batched and the CLI test the results bit for bit)."""

import jax
import numpy as np
import pytest

from jaxcable._pipeline import batch_mesh, check_mesh, chunk_width, padded


def _buckets(chunk_size):
    """The rule as written: 256 (or the whole chunk if smaller), then the powers of two
    below an eighth, then multiples of the eighth."""
    eighth = -(-chunk_size // 8)
    floor = min(256, chunk_size)
    powers = [1 << k for k in range(64) if (1 << k) < eighth]
    above = {*powers, *range(eighth, chunk_size + eighth, eighth)}
    return sorted({floor, *(b for b in above if b > floor)})


@pytest.mark.parametrize("chunk_size", [1, 7, 64, 100, 300, 2_000, 65_536])
@pytest.mark.parametrize("n_dev", [1, 3])
def test_chunk_width_is_the_smallest_bucket(chunk_size, n_dev):
    buckets = _buckets(chunk_size)
    rows = sorted(
        r
        for r in {1, 2, 3, 9, chunk_size, *range(1, chunk_size + 1, max(1, chunk_size // 50))}
        if r <= chunk_size
    )
    for r in rows:
        want = min(next(b for b in buckets if b >= r), chunk_size)
        want = -(-want // n_dev) * n_dev
        assert chunk_width(r, chunk_size, n_dev) == want, r
    # Few widths for every number of rows: at most log2(chunk / 8) + 8 + 1.
    widths = {chunk_width(r, chunk_size) for r in range(1, chunk_size + 1)}
    assert len(widths) <= max(1, chunk_size // 8).bit_length() + 9
    with pytest.raises(ValueError):
        chunk_width(0, chunk_size)
    with pytest.raises(ValueError):
        chunk_width(chunk_size + 1, chunk_size)


def test_padding_repeats_the_last_row():
    a = np.array([3.0, 1.0, 2.0])
    np.testing.assert_array_equal(padded(a, 5), [3.0, 1.0, 2.0, 2.0, 2.0])
    assert padded(a, 3) is a


def test_meshes_are_process_local():
    mesh = batch_mesh()
    assert mesh.axis_names == ("batch",)
    assert list(mesh.devices.flat) == jax.local_devices()
    check_mesh("t", mesh)
    with pytest.raises(ValueError, match="at least one device"):
        batch_mesh([])
    other = jax.sharding.Mesh(np.array(jax.local_devices()), ("rows",))
    with pytest.raises(ValueError, match="1-D with axis 'batch'"):
        check_mesh("t", other)
