"""The bracketed root engine of ``jaxcable._engine`` under each policy preset, on roots
with closed forms."""

import dataclasses

import jax.numpy as jnp
import numpy as np
import pytest

from jaxcable._engine import (
    DIRECT,
    DIRECT_SECANT,
    NESTED,
    STATIONARY,
    Evaluation,
    Policy,
    bracketed_root,
)


def _cube(y, target, order):
    g = y**3 - target
    curvature = 6.0 * y if order == 2 else None
    return Evaluation(g, 3.0 * y**2, g > 0, jnp.abs(g) <= 4e-16 * target, curvature)


@pytest.mark.parametrize("policy", [DIRECT, DIRECT_SECANT, NESTED, STATIONARY])
@pytest.mark.parametrize("n", [5, 100])  # 100: the pending lanes are regrouped
def test_every_preset_finds_cube_roots_from_poor_guesses(policy, n):
    target = np.geomspace(1e-6, 1e6, n)
    y, iterations, done = bracketed_root(
        _cube, jnp.ones(n), jnp.asarray(target), tol=1e-13, max_iter=200, policy=policy
    )
    assert bool(np.all(done))
    np.testing.assert_allclose(np.asarray(y), np.cbrt(target), rtol=1e-12)
    assert int(np.max(iterations)) < 200


def test_policy_is_frozen_and_hashable():
    assert hash(NESTED) == hash(Policy(guard_crawl=True, regroup=False))
    with pytest.raises(dataclasses.FrozenInstanceError):
        DIRECT.secant = True  # type: ignore[misc]
