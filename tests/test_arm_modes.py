"""The arms' bending modes (sprayboom.plant.arm_modes): cantilever shapes, normalised at the tip."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import integrate

from sprayboom.plant.arm_modes import eigenvalue, first_moment, mode_shape, second_moment, shape_integrals


def test_eigenvalues_are_the_cantilever_roots():
    for mode, b in ((1, 1.8751), (2, 4.6941)):
        assert eigenvalue(mode) == pytest.approx(b, abs=1e-4)
        assert np.cos(eigenvalue(mode)) * np.cosh(eigenvalue(mode)) == pytest.approx(-1.0, abs=1e-9)
    assert (eigenvalue(2) / eigenvalue(1)) ** 2 == pytest.approx(6.267, abs=1e-3)


def test_shapes_are_clamped_at_the_hinge_free_at_the_tip_and_orthogonal():
    x = np.linspace(0.0, 1.0, 20001)
    for mode in (1, 2):
        phi = mode_shape(mode, x)
        assert phi[0] == pytest.approx(0.0, abs=1e-12) and phi[-1] == pytest.approx(1.0)
        slope = np.gradient(phi, x)
        assert slope[0] == pytest.approx(0.0, abs=1e-3)  # clamped: no slope at the hinge
        curvature = np.gradient(slope, x)
        assert abs(curvature[-3]) < 1e-2 * np.abs(curvature).max()  # free tip: no moment
        assert shape_integrals(mode, mode)[0] == pytest.approx(0.25, rel=1e-9)  # tip-normalised
    assert shape_integrals(1, 2)[0] == pytest.approx(0.0, abs=1e-9)


def test_moments_are_the_integrals_of_the_shapes():
    for mode in (1, 2):
        assert first_moment(mode) == pytest.approx(integrate.quad(lambda x: mode_shape(mode, x), 0, 1)[0])
        assert second_moment(mode) == pytest.approx(integrate.quad(lambda x: x * mode_shape(mode, x), 0, 1)[0])
