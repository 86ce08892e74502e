"""Quickstart: the README's usage example as a runnable script.

Run: python examples/quickstart.py
"""

import jax

jax.config.update("jax_enable_x64", True)  # float64; leave it out for float32

import jax.numpy as jnp  # noqa: E402

import jaxcable  # noqa: E402

# A 4 mm steel cable: mu = 0.079 kg/m, E = 100 GPa, A = 12.6 mm^2 (g = 9.81 by default).
steel = jaxcable.Cable(mu=0.079, E=100e9, A=1.2566e-5)

# One cable: the O end at the origin, the other end 5 m across and 2 m down, 8 m long.
sol = jaxcable.solve(5.0, -2.0, 8.0, steel)
print(f"tension at the (x, z) end: Fx = {sol.Fx:.4f} N, Fz = {sol.Fz:.4f} N, |T| = {sol.T:.4f} N")
print(f"tension at the O end:      Fx = {sol.Fx_O:.4f} N, Fz = {sol.Fz_O:.4f} N")
print(f"converged: {bool(sol.converged)} after {int(sol.iterations)} root updates")

# Check: the forward model (15.1) puts the end back where it was.
x, z = jaxcable.forward(sol.Fx, sol.Fz, 8.0, steel)
print(f"forward(solve(.)) = ({x:.15f}, {z:.15f})")

# Arrays broadcast: a whole workspace grid in one compiled call.
xs, zs = jnp.meshgrid(jnp.linspace(1.0, 6.0, 4), jnp.linspace(-3.0, 3.0, 3))
grid = jaxcable.solve(xs, zs, 8.0, steel)
print("Fx over a 3 x 4 grid:\n", grid.Fx)

# vmap works too, e.g. over cables of different material.
cables = jaxcable.Cable(mu=jnp.array([0.02, 0.079, 0.3]), E=100e9, A=1.2566e-5)
in_axes = (None, None, None, jaxcable.Cable(0, None, None, None))
many = jax.vmap(jaxcable.solve, in_axes=in_axes)(5.0, -2.0, 8.0, cables)
print("Fx for three cable weights:", many.Fx)


# Gradients: how the end tension changes with the paid-out length and with stiffness.
def tension(L, E):
    return jaxcable.solve(5.0, -2.0, L, jaxcable.Cable(0.079, E, 1.2566e-5)).T


dT_dL, dT_dE = jax.grad(tension, argnums=(0, 1))(8.0, 100e9)
print(f"dT/dL = {dT_dL:.6f} N/m, dT/dE = {dT_dE:.3e} N/Pa")
