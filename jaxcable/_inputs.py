"""The input layer: the domain rule, written once, and inputs as a pytree.

``prepare_inputs`` broadcasts named inputs to one shape and dtype, raises for eager values
that break the rule (``broken_rule``) and returns the validity mask of traced ones;
``CableInputs`` carries a solve's geometry, material and mask through ``jit`` with the
normalised quantities of (15.7) as properties. The API, the CLI's row checks
(``broken_lanes``) and every caller's extras use this rule.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
from jax.typing import ArrayLike

from ._cable import Cable
from ._model import chord_excess

#: Inputs that must be positive normal numbers of the working dtype; every input must be
#: finite. ``jaxcable._inputs`` holds the domain rule (``broken_rule``); the API and the CLI's
#: row checks both use it.
POSITIVE = ("x", "L", "mu", "E", "A", "g")
#: Inputs that must be finite and >= 0: the seabed's friction coefficient and depth
#: (``jaxcable.Seabed``).
NON_NEGATIVE = ("friction", "depth")
#: The floating dtypes jaxcable computes in.
DTYPES = (np.dtype(np.float32), np.dtype(np.float64))


def is_concrete(value) -> bool:
    """True for a value known in Python (not a tracer under ``jit``/``vmap``/``grad``)."""
    return not isinstance(value, jax.core.Tracer)


def broken_rule(name: str, value: float, dtype=np.float64) -> str | None:
    """The domain rule that ``value`` of input ``name`` breaks in ``dtype``, or None.

    The rule, written once for the API and the CLI: every input is finite in ``dtype``
    (after rounding to it), those in ``NON_NEGATIVE`` are >= 0, and those in ``POSITIVE``
    are normal numbers > 0 there,
    i.e. at least ``np.finfo(dtype).smallest_normal`` (subnormal and zero lengths,
    positions ``x`` and material values are invalid; XLA on CPU flushes subnormals to zero,
    so eager calls and ``jit`` could not agree on them otherwise).
    """
    bad = broken_lanes(name, np.asarray(value, np.float64), dtype)
    return rule(name, dtype) if bool(bad) else None


def rule(name: str, dtype=np.float64) -> str:
    """The text of the domain rule for input ``name`` in ``dtype``."""
    if name in POSITIVE:
        tiny = float(np.finfo(dtype).smallest_normal)
        return f"must be finite and > 0 (a normal {np.dtype(dtype).name}, >= {tiny:.4g})"
    if name in NON_NEGATIVE:
        return "must be finite and >= 0"
    return f"must be finite in {np.dtype(dtype).name}"


def broken_lanes(name: str, host: np.ndarray, dtype) -> np.ndarray:
    """Boolean mask of the entries of the host array ``host`` that break the rule of
    ``broken_rule`` for input ``name`` once rounded to ``dtype``."""
    with np.errstate(over="ignore", invalid="ignore"):
        values = np.asarray(host).astype(dtype)
    bad = ~np.isfinite(values)
    if name in POSITIVE:
        bad |= ~(values >= np.finfo(dtype).smallest_normal)
    elif name in NON_NEGATIVE:
        bad |= ~(values >= 0)
    return bad


def valid_lanes(name: str, array: jax.Array) -> jax.Array:
    """``broken_lanes`` (negated) in the graph, for traced inputs."""
    ok = jnp.isfinite(array)
    if name in POSITIVE:
        ok &= array >= np.finfo(array.dtype).smallest_normal
    elif name in NON_NEGATIVE:
        ok &= array >= 0
    return ok


def as_input(caller: str, name: str, value):
    """``value`` as solve takes it: lists and tuples as NumPy arrays, Python ints beyond
    int64 as floats; TypeError for a dtype jaxcable cannot compute in."""
    if isinstance(value, (list, tuple)):
        try:
            value = np.asarray(value)
        except jax.errors.TracerArrayConversionError:  # a list of traced values (jit)
            value = jnp.asarray(value)
        if value.dtype == object:  # e.g. Python ints beyond int64
            value = value.astype(np.float64)
    elif type(value) is int and not -(2**63) <= value < 2**63:
        value = float(value)
    dtype = getattr(value, "dtype", None)
    if dtype is None and not isinstance(value, (bool, int, float)):
        if isinstance(value, complex):
            dtype = np.dtype(complex)
        else:
            raise TypeError(
                f"{caller}: {name} must be a real number or array of them; got "
                f"{type(value).__name__}"
            )
    if dtype is not None:
        dtype = np.dtype(dtype)
        if dtype.kind == "c":
            raise TypeError(
                f"{caller}: {name} is complex ({dtype}); pass real values (e.g. {name}.real)"
            )
        if dtype.kind == "f" and dtype not in DTYPES or dtype.kind not in "biuf":
            raise TypeError(
                f"{caller}: {name} has dtype {dtype}; jaxcable computes in float32 or float64:"
                f" pass {name}.astype(np.float32) or a float64 array"
            )
    return value


def prepare_inputs(caller: str, **named: ArrayLike) -> tuple[dict[str, jax.Array], jax.Array]:
    """Broadcast inputs to one shape and the common floating dtype; check eager values.

    Lists and tuples are taken as NumPy arrays; complex, float16 and bfloat16 inputs raise
    ``TypeError`` naming the argument. Eager (untraced) inputs that break the domain rule
    (``broken_rule``) raise ``ValueError`` naming the argument. Traced inputs cannot be
    checked in Python; the returned ``valid`` mask marks lanes that obey the rule (the
    same rule: the mask is computed in the graph from the values rounded to the working
    dtype), and callers return NaN with ``Status.INVALID_INPUT`` elsewhere.
    """
    named = {k: as_input(caller, k, v) for k, v in named.items()}
    dtype = jnp.result_type(*named.values(), float)
    # Host values stay on the host (NumPy): in JAX each conversion, broadcast and check
    # below would compile a small program for every new shape of an eager call.
    xp = np if not any(isinstance(v, jax.Array) for v in named.values()) else jnp
    with np.errstate(over="ignore"):  # out of float32's range: the rule below names it
        arrays = {k: xp.asarray(v, dtype) for k, v in named.items()}
    shape = np.broadcast_shapes(*(np.shape(a) for a in arrays.values()))
    arrays = {k: xp.broadcast_to(a, shape) for k, a in arrays.items()}
    for name, value in named.items():
        if not is_concrete(value):
            continue
        host = np.asarray(value)
        if host.dtype.kind != "f":
            host = host.astype(np.float64)
        bad = broken_lanes(name, host, dtype)
        if bad.any():
            where = (
                "" if host.ndim == 0 else f" at index {tuple(int(i) for i in np.argwhere(bad)[0])}"
            )
            raise ValueError(
                f"{caller}: {name} {rule(name, dtype)}; got {host[bad].ravel()[0]!r}{where}"
            )
    if xp is np:  # every value was checked above and obeys the rule
        return arrays, np.ones(shape, bool)
    valid = jnp.ones(shape, bool)
    for name, a in arrays.items():
        valid &= valid_lanes(name, a)
    return arrays, valid


def sanitize(arrays: dict[str, jax.Array], valid: jax.Array) -> dict[str, jax.Array]:
    """Replace invalid lanes by a harmless valid cable, so no NaN reaches the loop or the
    derivative rule (the first half of the "double where")."""
    stand_in = {"z": 0.0}
    return {k: jnp.where(valid, a, stand_in.get(k, 1.0)) for k, a in arrays.items()}


class _Material:
    """The weight and axial stiffness of an input pytree's ``cable``."""

    @property
    def w(self) -> jax.Array:
        """Weight per unit unstrained length, N/m."""
        return self.cable.mu * self.cable.g

    @property
    def EA(self) -> jax.Array:
        """Axial stiffness, N."""
        return self.cable.E * self.cable.A


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class CableInputs(_Material):
    """One solve's inputs, broadcast to one shape and dtype (a pytree).

    Attributes:
        x, z: end position, m (``z`` up); L: unstrained length, m.
        cable: the material, its fields broadcast like ``x``.
        valid: lanes that obey the domain rule (``broken_rule``).
    """

    x: jax.Array
    z: jax.Array
    L: jax.Array
    cable: Cable
    valid: jax.Array

    @classmethod
    def prepare(cls, caller: str, x: ArrayLike, z: ArrayLike, L: ArrayLike, cable: Cable):
        """``prepare_inputs`` of the geometry and the material, as ``CableInputs``."""
        c = cable
        a, valid = prepare_inputs(caller, x=x, z=z, L=L, mu=c.mu, E=c.E, A=c.A, g=c.g)
        material = Cable(mu=a["mu"], E=a["E"], A=a["A"], g=a["g"])
        return cls(a["x"], a["z"], a["L"], material, valid)

    def sanitized(self) -> CableInputs:
        """Invalid lanes replaced by a harmless valid cable (``sanitize``)."""
        c = self.cable
        a = sanitize(dict(x=self.x, z=self.z, L=self.L, mu=c.mu, E=c.E, A=c.A, g=c.g), self.valid)
        material = Cable(mu=a["mu"], E=a["E"], A=a["A"], g=a["g"])
        return CableInputs(a["x"], a["z"], a["L"], material, self.valid)

    @property
    def eps(self) -> jax.Array:
        """The strain parameter ``w L / (2 EA)`` of (15.7)."""
        return self.w * self.L / (2.0 * self.cable.E * self.cable.A)

    @property
    def x_m(self) -> jax.Array:
        """``x / L``."""
        return self.x / self.L

    @property
    def z_m(self) -> jax.Array:
        """``z / L``."""
        return self.z / self.L

    @property
    def rm1(self) -> jax.Array:
        """``r^2 - 1 = (x^2 + z^2 - L^2) / L^2``, accurate (``chord_excess``)."""
        return chord_excess(self.x, self.z, self.L)


def require(caller: str, name: str, ok: jax.Array, text: str, *shown: tuple[str, jax.Array]):
    """A caller's extra rule on top of the domain rule (e.g. ``Fx > 0`` for ``profile``):
    ``ok`` is the mask of the lanes that obey it. Eager masks with a broken lane raise
    ``ValueError`` ``"{caller}: {name} {text}; got ..."``, showing the first broken lane's
    values of ``shown`` (``(label, array)`` pairs; an empty label shows the bare value);
    traced masks are returned for the caller's validity mask."""
    if is_concrete(ok):
        bad = ~np.asarray(ok)
        if bad.any():
            got = " with ".join(
                f"{label} = {np.asarray(a)[bad].ravel()[0]!r}"
                if label
                else repr(np.asarray(a)[bad].ravel()[0])
                for label, a in shown
            )
            raise ValueError(f"{caller}: {name} {text}" + (f"; got {got}" if got else ""))
    return ok


def _material(a: dict[str, jax.Array]) -> Cable:
    return Cable(mu=a["mu"], E=a["E"], A=a["A"], g=a["g"])


def _fields(cable: Cable) -> dict[str, ArrayLike]:
    return dict(mu=cable.mu, E=cable.E, A=cable.A, g=cable.g)


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class EndInputs(_Material):
    """An end position and the material, without a length (a pytree): the inputs of
    ``min_tension`` and, with the wanted end tension ``T``, of ``length_for_tension``.

    Attributes:
        x, z: end position, m (``z`` up).
        cable: the material, its fields broadcast like ``x``.
        valid: lanes that obey the domain rule (and ``T > 0``).
        T: wanted tension magnitude at the ``(x, z)`` end, N, or None.
    """

    x: jax.Array
    z: jax.Array
    cable: Cable
    valid: jax.Array
    T: jax.Array | None = None

    @classmethod
    def prepare(cls, caller: str, x: ArrayLike, z: ArrayLike, cable: Cable, T=None):
        """``prepare_inputs`` of the end, the material and ``T`` (which must be > 0)."""
        wanted = {} if T is None else dict(T=T)
        a, valid = prepare_inputs(caller, x=x, z=z, **wanted, **_fields(cable))
        if T is not None:
            valid &= require(caller, "T", a["T"] > 0, "must be > 0", ("", a["T"]))
        return cls(a["x"], a["z"], _material(a), valid, a.get("T"))

    def sanitized(self) -> EndInputs:
        """Invalid lanes replaced by a harmless valid cable (``sanitize``)."""
        wanted = {} if self.T is None else dict(T=self.T)
        a = sanitize(dict(x=self.x, z=self.z, **wanted, **_fields(self.cable)), self.valid)
        return EndInputs(a["x"], a["z"], _material(a), self.valid, a.get("T"))

    def lane(self, index: tuple[int, ...]) -> EndInputs:
        """The inputs of one lane (eager inputs)."""
        return jax.tree.map(lambda a: a[index], self)

    @property
    def chord(self) -> jax.Array:
        """Distance between the ends, m."""
        return jnp.hypot(self.x, self.z)


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class TensionInputs(_Material):
    """A cable given by its end tension, and arc lengths along it (a pytree): the inputs of
    ``profile`` and ``tension_along``.

    Attributes:
        Fx, Fz: tension at the ``(x, z)`` end, N; L: unstrained length, m.
        cable: the material; s: unstrained arc length from the O end, m.
        valid: lanes that obey the domain rule, ``Fx > 0`` (15.2) and ``0 <= s <= L``.
    """

    Fx: jax.Array
    Fz: jax.Array
    L: jax.Array
    cable: Cable
    s: jax.Array
    valid: jax.Array

    @classmethod
    def prepare(cls, caller: str, Fx, Fz, L, cable: Cable, s):
        """``prepare_inputs`` of the tension, length, material and ``s``, with the rules
        ``Fx > 0`` and ``s`` in ``[0, L]``."""
        a, valid = prepare_inputs(caller, Fx=Fx, Fz=Fz, L=L, **_fields(cable), s=s)
        valid &= require(caller, "Fx", a["Fx"] > 0, "must be > 0 (15.2)", ("", a["Fx"]))
        inside = (a["s"] >= 0) & (a["s"] <= a["L"])
        valid &= require(caller, "s", inside, "must lie in [0, L]", ("s", a["s"]), ("L", a["L"]))
        return cls(a["Fx"], a["Fz"], a["L"], _material(a), a["s"], valid)

    def sanitized(self) -> TensionInputs:
        """Invalid lanes replaced by stand-ins ``Fx = Fz = L = s = 1`` (a valid cable)."""
        fields = dict(Fx=self.Fx, Fz=self.Fz, L=self.L, **_fields(self.cable), s=self.s)
        a = sanitize(fields, self.valid)
        return TensionInputs(a["Fx"], a["Fz"], a["L"], _material(a), a["s"], self.valid)


def _components(caller: str, name: str, value) -> dict[str, ArrayLike]:
    """A ``(..., 3)`` point as named components for ``prepare_inputs``; Python sequences
    stay Python scalars so they do not fix the dtype (weak typing)."""
    if isinstance(value, (tuple, list)):
        parts = list(value)
        if len(parts) != 3:
            raise ValueError(f"{caller}: {name} must have 3 components, got {len(parts)}")
        return {f"{name}[{i}]": parts[i] for i in range(3)}
    if not isinstance(value, np.ndarray):
        value = jnp.asarray(value)
    if value.shape[-1:] != (3,):
        raise ValueError(
            f"{caller}: {name} must have a last axis of length 3, got shape {value.shape}"
        )
    return {f"{name}[{i}]": value[..., i] for i in range(3)}


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class SpatialInputs:
    """A cable between an exit point P and an attachment point B in 3-D (a pytree), the
    inputs of ``cable_forces_3d`` and ``stiffness_3d``, with the plane of the cable
    (section 8 of docs/theory.md) as properties.

    Attributes:
        P, B: the points, m, shape ``(..., 3)``; L: unstrained length, m, shape ``(...)``.
        cable: the material, its fields broadcast like ``L``.
        up: unit vector against gravity, ``(..., 3)``.
        valid: lanes that obey the domain rule and have a non-zero ``up``.
    """

    P: jax.Array
    B: jax.Array
    L: jax.Array
    cable: Cable
    up: jax.Array
    valid: jax.Array

    @classmethod
    def prepare(cls, caller: str, P, B, L, cable: Cable, up) -> SpatialInputs:
        """Broadcast P, B, up ``(..., 3)``, L and the material to one leading shape and
        dtype with ``prepare_inputs``; ``up`` must be non-zero, and is normalised. Invalid
        lanes are sanitised (harmless values; ``up`` then ``(1, 1, 1) / sqrt(3)``)."""
        named: dict[str, ArrayLike] = {}
        for name, value in (("P", P), ("B", B), ("up", up)):
            named.update(_components(caller, name, value))
        a, valid = prepare_inputs(caller, **named, L=L, **_fields(cable))
        # Host values stay on the host, as in prepare_inputs (every value obeys the rule).
        xp = np if isinstance(valid, np.ndarray) else jnp
        up_norm = xp.linalg.norm(cls._point(a, "up", xp), axis=-1)
        valid &= require(caller, "up", up_norm > 0, "must be a non-zero vector")
        if xp is jnp:
            a = sanitize(a, valid)
        u = cls._point(a, "up", xp)
        u = u / xp.linalg.norm(u, axis=-1, keepdims=True)
        fluid = {k: getattr(cable, k) for k in ("rho_fluid", "A_displaced")}
        material = dataclasses.replace(_material(a), **fluid)
        return cls(cls._point(a, "P", xp), cls._point(a, "B", xp), a["L"], material, u, valid)

    @staticmethod
    def _point(a: dict[str, jax.Array], name: str, xp=jnp) -> jax.Array:
        return xp.stack([a[f"{name}[{i}]"] for i in range(3)], axis=-1)

    @property
    def d(self) -> jax.Array:
        """``B - P``, m."""
        return self.B - self.P

    @property
    def z(self) -> jax.Array:
        """Height of B above P, ``d . up``, m (NumPy for host inputs)."""
        return (self.d * self.up).sum(axis=-1)

    @property
    def d_h(self) -> jax.Array:
        """Horizontal part of ``d``, ``d - z up``, m."""
        return self.d - self.z[..., None] * self.up

    @property
    def x2(self) -> jax.Array:
        """Squared horizontal distance ``|d_h|^2``, m^2."""
        d_h = self.d_h
        return jnp.sum(d_h * d_h, axis=-1)
