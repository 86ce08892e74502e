"""The one implicit-function rule of ``jaxcable._implicit``, scalar and vector, against
closed forms and finite differences (forward, reverse and second order)."""

import jax
import jax.numpy as jnp
import numpy as np

from jaxcable._implicit import dense_solve, implicit_root


def _sqrt_residual(y, a, opts):
    return y * y - a


@implicit_root(_sqrt_residual)
def _sqrt(a, opts):
    y = jax.lax.fori_loop(0, 40, lambda i, y: 0.5 * (y + a / y), jnp.ones_like(a) + a)
    return y, jnp.zeros(a.shape, jnp.int32)


@jax.jit
def _sqrt_derivatives(a):
    """The root and its derivatives, jitted whole (one program; eager, each transformed
    piece would compile on its own)."""

    def f(a):
        return _sqrt(a, None)[0]

    one = jax.vmap(jax.grad(f))(a)
    two = jax.vmap(jax.grad(jax.grad(f)))(a)
    _, tangent = jax.jvp(f, (a,), (jnp.ones_like(a),))
    return f(a), one, two, tangent


def test_scalar_rule_gives_the_derivatives_of_the_square_root():
    a = np.array([0.25, 2.0, 9.0])
    y, one, two, tangent = (np.asarray(v) for v in _sqrt_derivatives(a))
    np.testing.assert_allclose(y, np.sqrt(a), rtol=1e-15)
    np.testing.assert_allclose(one, 0.5 / np.sqrt(a), rtol=1e-14)
    np.testing.assert_allclose(two, -0.25 * a**-1.5, rtol=1e-13)
    np.testing.assert_allclose(tangent, one, rtol=1e-15)


_M = np.array([[3.0, 1.0, 0.0], [0.5, 4.0, 1.0], [0.0, 1.0, 2.0]])


def _cubic_residual(y, theta, opts):
    a, k = theta
    return jnp.asarray(_M) @ y + k * y**3 - a


@implicit_root(_cubic_residual, dense_solve)
def _cubic(theta, opts):
    def step(i, y):
        J = jnp.asarray(_M) + jnp.diag(3.0 * theta[1] * y**2)
        return y - jnp.linalg.solve(J, _cubic_residual(y, theta, opts))

    y = jax.lax.fori_loop(0, 50, step, jnp.zeros_like(theta[0]))
    return y, jnp.int32(50), jnp.linalg.norm(_cubic_residual(y, theta, opts))


@jax.jit
def _cubic_derivatives(a, k, h):
    """The root, dy/da forward and reverse, dy/dk, the second derivative and central
    differences of the reverse Jacobian in a[0] with step h, jitted whole (one program)."""

    def f(a, k):
        return _cubic((a, k), None)[0]

    jac = jax.jacrev(f)
    second = jax.jacfwd(jac)(a, k)[:, :, 0]
    fd = (jac(a.at[0].add(h), k) - jac(a.at[0].add(-h), k)) / (2 * h)
    return f(a, k), jax.jacfwd(f)(a, k), jac(a, k), jax.jacfwd(f, 1)(a, k), second, fd


def test_vector_rule_matches_the_inverse_jacobian_and_finite_differences():
    a, k = np.array([1.0, -2.0, 0.5]), np.float64(0.3)
    out = (np.asarray(v) for v in _cubic_derivatives(a, k, 1e-5))
    y, forward, reverse, dk, second, fd = out
    J = _M + np.diag(3 * 0.3 * y**2)
    expected = np.linalg.inv(J)  # dy/da
    np.testing.assert_allclose(forward, expected, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(reverse, expected, rtol=1e-12, atol=1e-14)
    # dy/dk = -J^-1 y^3, and the second derivative by central differences of dy/da.
    np.testing.assert_allclose(dk, -expected @ y**3, rtol=1e-12)
    np.testing.assert_allclose(second, fd, rtol=1e-6, atol=1e-9)


def test_a_root_keeps_its_loops_name():
    """The root is named after its loop (it names the compiled program and, through
    ``_fast.lean_jit``, its stored copy): two roots never share a name (it was "root" in
    ``jaxcable._implicit`` for every one)."""
    from jaxcable.cdpr import _equilibrium, _inverse, _pulley

    assert (_sqrt.__name__, _sqrt.__module__) == ("_sqrt", __name__)
    assert _sqrt.__qualname__ == "_sqrt"
    roots = (_equilibrium._pose_root, _inverse._lengths_root, _pulley._root)
    names = {f"{r.__module__}.{r.__qualname__}" for r in roots}
    assert names == {
        "jaxcable.cdpr._equilibrium._pose_root",
        "jaxcable.cdpr._inverse._lengths_root",
        "jaxcable.cdpr._pulley._root",
    }
