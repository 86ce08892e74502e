"""The options of a solve, as one hashable object (static under ``jit``)."""

from __future__ import annotations

import dataclasses

import numpy as np

#: Root update of the robust loop: exact slope ("newton") or through two points ("secant").
METHODS = ("secant", "newton")
#: "robust" (bracketed, our guesses) or "chapter" (Algorithm 1 of Sect. 15.5 as printed).
ALGORITHMS = ("robust", "chapter")
#: Basis functions of the guess (15.14).
BASES = ("power", "acosh")


def check_tol(tol, name: str = "tol") -> None:
    """Raise for a tolerance that is not None or a real number with ``0 < tol < 1``."""
    if tol is None:
        return
    if isinstance(tol, bool) or not isinstance(tol, (int, float, np.floating, np.integer)):
        raise TypeError(f"{name} must be a float with 0 < {name} < 1 (or None), got {tol!r}")
    if not (0.0 < float(tol) < 1.0):
        raise ValueError(
            f"{name} must be finite with 0 < {name} < 1 (or None for the default), got {tol!r}"
        )


def check_max_iter(max_iter, name: str = "max_iter") -> None:
    """Raise ``ValueError`` unless ``max_iter`` is a positive int."""
    if isinstance(max_iter, bool) or not (isinstance(max_iter, int) and max_iter >= 1):
        raise ValueError(f"{name} must be a positive int, got {max_iter!r}")


@dataclasses.dataclass(frozen=True)
class Options:
    """Options of ``jaxcable.solve`` (hashable: one compilation per distinct value).

    Attributes:
        method: ``"secant"`` or ``"newton"`` (``METHODS``).
        basis: ``"power"`` or ``"acosh"``, the basis of the guess (15.14).
        algorithm: ``"robust"`` or ``"chapter"`` (``ALGORITHMS``).
        tol: stopping tolerance on the psi update (None: ``default_tol`` of the dtype).
        max_iter: most root updates per cable.
        fast: use the CPU-specific arithmetic of ``jaxcable._fast`` (default); False is
            the plain ``jax.numpy`` path, equal to a few ulp.

    Examples:
        >>> from jaxcable._options import Options
        >>> opts = Options(method="newton").replace(max_iter=10)
        >>> opts.method, opts.max_iter, opts.fast
        ('newton', 10, True)
    """

    method: str = "secant"
    basis: str = "power"
    algorithm: str = "robust"
    tol: float | None = None
    max_iter: int = 25
    fast: bool = True

    def __post_init__(self):
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {self.method!r}")
        if self.basis not in BASES:
            raise ValueError(f"basis must be one of {BASES}, got {self.basis!r}")
        if self.algorithm not in ALGORITHMS:
            raise ValueError(f"algorithm must be one of {ALGORITHMS}, got {self.algorithm!r}")
        check_max_iter(self.max_iter)
        check_tol(self.tol)
        if not isinstance(self.fast, bool):
            raise TypeError(f"fast must be a bool, got {self.fast!r}")

    @classmethod
    def names(cls) -> tuple[str, ...]:
        """The option names, in order."""
        return tuple(field.name for field in dataclasses.fields(cls))

    @classmethod
    def of(cls, options: Options | None = None, /, **named) -> Options:
        """``options`` with the keyword options ``named`` on top (TypeError for an
        unknown name)."""
        unknown = sorted(set(named) - set(cls.names()))
        if unknown:
            raise TypeError(f"unexpected options {unknown}; the options are {cls.names()}")
        base = cls() if options is None else options
        if not isinstance(base, cls):
            raise TypeError(f"options must be a jaxcable Options, got {type(base).__name__}")
        return base.replace(**named) if named else base

    def replace(self, **changes) -> Options:
        """A copy with ``changes``."""
        return dataclasses.replace(self, **changes)

    def as_dict(self) -> dict:
        """The options as keyword arguments of ``jaxcable.solve``."""
        return dataclasses.asdict(self)
