"""Tests of controller.assemble: K = V diag(k_t, k_r) U^T, Tustin, the sampled-loop check, and
the design file it produces (written and read by fmubuild.controller_design)."""

from __future__ import annotations

import json
import math

import control as ct
import numpy as np
import pytest

from controller.assemble import (U, V, assemble_mimo, channel_provenance, check_loop, discretise_controller,
                                 plant_mimo, to_controller_design, tustin)
from controller.hinf import mixed_sensitivity
from fmubuild.controller_design import MAX_STATES, DesignError, read_design, write_design
from tests.test_robustness import TWO_PI, WEIGHT, rotation_plant, translation_plant


# ---------------------------------------------------------------------------------------------
# assembly, discretisation, design file
# ---------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def channel_designs():
    return (mixed_sensitivity(translation_plant(), WEIGHT, 1.5),
            mixed_sensitivity(rotation_plant(), WEIGHT, 1.5))


def test_mimo_controller_matches_hand_formula(channel_designs):
    dt, dr = channel_designs
    K = assemble_mimo(dt.K, dr.K)
    assert K.nstates == dt.order + dr.order
    for f in (0.05, 0.7, 2.0, 15.0):
        sj = 2j * math.pi * f
        kt, kr = complex(dt.K(sj)), complex(dr.K(sj))
        # V diag(kt, kr) U^T worked out by hand: 1/2 [[kt + kr, kt - kr], [kt - kr, kt + kr]]
        hand = 0.5 * np.array([[kt + kr, kt - kr], [kt - kr, kt + kr]])
        assert np.allclose(np.asarray(K(sj)), hand, rtol=1e-10, atol=1e-12)
    assert np.allclose(V @ np.diag([1.0, 2.0]) @ U.T, 0.5 * np.array([[3, -1], [-1, 3]]))


def test_tustin_matches_python_control_and_prewarp(channel_designs):
    dt, _ = channel_designs
    Ts, fp = 0.01, 1.0
    ours = tustin(dt.K, Ts, prewarp_hz=fp)
    ref = ct.sample_system(dt.K, Ts, method="bilinear", prewarp_frequency=TWO_PI * fp)
    z = np.exp(2j * math.pi * np.array([0.1, 1.0, 10.0, 40.0]) * Ts)
    assert np.allclose(np.asarray(ours(z)).ravel(), np.asarray(ref(z)).ravel(), rtol=1e-9)
    assert complex(ours(np.exp(2j * math.pi * fp * Ts))) == pytest.approx(
        complex(dt.K(2j * math.pi * fp)), rel=1e-9)


@pytest.mark.parametrize("Ts", [1e-3, 1e-2])
def test_discrete_mimo_controller_stabilises_the_2x2_plant(channel_designs, Ts):
    dt, dr = channel_designs
    ctrl = discretise_controller(dt.K, dr.K, Ts, prewarp_hz=math.sqrt(0.4 * 3.0))
    # FMU convention: u = C x + D y realises -K
    Kd = tustin(-assemble_mimo(dt.K, dr.K), Ts, prewarp_hz=math.sqrt(0.4 * 3.0))
    assert np.allclose(ctrl.D, np.asarray(Kd.D))
    G = plant_mimo(translation_plant(), rotation_plant())
    Gd = ct.sample_system(G, Ts, method="zoh")
    for plant in (G, Gd):  # continuous (ZOH inside) and already discrete
        chk = check_loop(ctrl, plant)
        assert chk.well_posed and chk.stable, chk.spectral_radius
        assert chk.eigenvalues.size == ctrl.order + G.nstates
    assert check_loop(ctrl, G, delay_steps=1).stable
    # the check can fail: the same controller with the sign not folded in destabilises
    wrong = ct.ss(ctrl.A, ctrl.B, -ctrl.C, -ctrl.D, Ts)
    assert not check_loop(wrong, G).stable


def test_design_file_round_trip(channel_designs, tmp_path):
    dt, dr = channel_designs
    ctrl = discretise_controller(dt.K, dr.K, 0.005)
    design = to_controller_design(ctrl, {"translation": channel_provenance(dt),
                                         "rotation": channel_provenance(dr)})
    path = write_design(tmp_path / "controller.json", design)
    back = read_design(path)
    for key in "ABCD":
        assert np.array_equal(getattr(back, key), getattr(ctrl, key))
    assert back.Ts == 0.005
    assert back.provenance["translation"]["beta"] == pytest.approx(1.5)
    assert "control" in back.provenance["software"]
    Kd = ct.ss(back.A, back.B, back.C, back.D, back.Ts)
    z = np.exp(2j * math.pi * 0.01 * 0.005)
    assert np.allclose(np.asarray(Kd(z)), np.asarray(ctrl.as_statespace()(z)))


def _good_doc() -> dict:
    n = 3
    return {"format": "sprayboom-controller-design", "version": 1, "Ts": 0.01,
            "inputs": ["a_left", "a_right"], "outputs": ["u_left", "u_right"],
            "A": (0.5 * np.eye(n)).tolist(), "B": np.ones((n, 2)).tolist(),
            "C": np.ones((2, n)).tolist(), "D": np.zeros((2, 2)).tolist(), "provenance": {}}


@pytest.mark.parametrize("field,mutate", [
    ("Ts", lambda d: d.pop("Ts")),
    ("Ts", lambda d: d.__setitem__("Ts", 0.0)),
    ("Ts", lambda d: d.__setitem__("Ts", -1e-3)),
    ("A", lambda d: d["A"][1].__setitem__(1, float("nan"))),
    ("B", lambda d: d.__setitem__("B", np.ones((3, 3)).tolist())),
    ("C", lambda d: d.__setitem__("C", np.ones((1, 3)).tolist())),
    ("D", lambda d: d["D"][0].__setitem__(0, float("inf"))),
    ("A", lambda d: d.update(A=np.eye(MAX_STATES + 1).tolist(),
                             B=np.ones((MAX_STATES + 1, 2)).tolist(),
                             C=np.ones((2, MAX_STATES + 1)).tolist())),
    ("A", lambda d: d.__setitem__("A", [[1.0, 2.0], [3.0]])),
    ("format", lambda d: d.__setitem__("format", "something-else")),
    ("version", lambda d: d.__setitem__("version", 2)),
    ("inputs", lambda d: d.__setitem__("inputs", ["a_right", "a_left"])),
    ("provenance", lambda d: d.__setitem__("provenance", [])),
])
def test_malformed_design_file_names_the_field(tmp_path, field, mutate):
    doc = _good_doc()
    mutate(doc)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(doc))  # json writes NaN/Infinity literals; the reader rejects
    with pytest.raises(DesignError) as info:
        read_design(path)
    assert info.value.field == field
    assert repr(field) in str(info.value) and str(path) in str(info.value)


def test_good_design_file_reads(tmp_path):
    path = tmp_path / "good.json"
    path.write_text(json.dumps(_good_doc()))
    assert read_design(path).A.shape == (3, 3)
    (tmp_path / "broken.json").write_text("{not json")
    with pytest.raises(DesignError) as info:
        read_design(tmp_path / "broken.json")
    assert info.value.field == "<file>"
