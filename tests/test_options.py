"""``jaxcable.Options``: one hashable options object, checked once, accepted by ``solve``
alongside the keyword options."""

import numpy as np
import pytest

import jaxcable
from jaxcable import Options

STEEL = jaxcable.Cable(mu=0.079, E=100e9, A=1.2566e-5)


def test_options_are_checked_and_hashable():
    assert hash(Options(method="newton")) == hash(Options(method="newton"))
    for bad, match in (
        (dict(method="halley"), "method must be one of"),
        (dict(basis="cubic"), "basis must be one of"),
        (dict(algorithm="fast"), "algorithm must be one of"),
        (dict(max_iter=0), "max_iter must be a positive int"),
        (dict(tol=2.0), "tol must be finite with 0 < tol < 1"),
    ):
        with pytest.raises(ValueError, match=match):
            Options(**bad)
    with pytest.raises(TypeError, match="fast must be a bool"):
        Options(fast=1)


def test_solve_takes_options_or_keywords_not_both():
    by_keyword = jaxcable.solve(5.0, -2.0, 8.0, STEEL, method="newton", max_iter=10)
    by_object = jaxcable.solve(5.0, -2.0, 8.0, STEEL, options=Options(method="newton", max_iter=10))
    for field in ("Fx", "Fz", "psi", "chi", "iterations", "status"):
        assert (
            np.asarray(getattr(by_keyword, field)).tobytes()
            == np.asarray(getattr(by_object, field)).tobytes()
        )
    with pytest.raises(TypeError, match="not both"):
        jaxcable.solve(5.0, -2.0, 8.0, STEEL, method="newton", options=Options())
    with pytest.raises(TypeError, match="options must be a jaxcable.Options"):
        jaxcable.solve(5.0, -2.0, 8.0, STEEL, options={"method": "newton"})
