"""Tests of sprayboom.controller.assemble: K = V diag(k_t, k_r) U^T, Tustin, the sampled-loop check, and
the design file it produces (written and read by sprayboom.fmubuild.design_file)."""

from __future__ import annotations

import json
import math

import control as ct
import numpy as np
import pytest

from sprayboom.controller.assemble import (U, V, assemble_mimo, channel_provenance, check_loop, discretise_controller,
                                           plant_mimo, to_design_file, tustin)
from sprayboom.controller.mixed_sensitivity import mixed_sensitivity
from sprayboom.fmubuild.design_file import MAX_STATES, DesignFileError, read_design_file, write_design_file


# ---------------------------------------------------------------------------------------------
# assembly, discretisation, design file
# ---------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def channel_designs(translation_plant, rotation_plant, weight4):
    return (mixed_sensitivity(translation_plant, weight4, 1.5),
            mixed_sensitivity(rotation_plant, weight4, 1.5))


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


@pytest.mark.parametrize("prewarp_hz", [None, 5.0])
def test_tustin_maps_a_known_pole_and_zero_as_worked_by_hand(prewarp_hz):
    """H(s) = (s + a)/(s + b) under s = c (z - 1)/(z + 1) is ((c + a) z + a - c)/((c + b) z + b - c):
    the zero goes to (c - a)/(c + a), the pole to (c - b)/(c + b), the DC gain a/b stays, with
    c = 2/Ts, or c = w_p / tan(w_p Ts / 2) pre-warped at w_p."""
    a, b, Ts = 2.0 * math.pi * 0.5, 2.0 * math.pi * 3.0, 0.01
    wp = None if prewarp_hz is None else 2 * math.pi * prewarp_hz
    c = 2.0 / Ts if wp is None else wp / math.tan(wp * Ts / 2)
    Hd = tustin(ct.tf([1.0, a], [1.0, b]), Ts, prewarp_hz=prewarp_hz)
    assert Hd.dt == Ts and Hd.nstates == 1
    assert ct.poles(Hd)[0] == pytest.approx((c - b) / (c + b), rel=1e-12)
    assert ct.zeros(Hd)[0] == pytest.approx((c - a) / (c + a), rel=1e-12)
    assert complex(Hd(1.0)) == pytest.approx(a / b, rel=1e-12)
    z = np.exp(1j * 0.3)
    assert complex(Hd(z)) == pytest.approx(((c + a) * z + a - c) / ((c + b) * z + b - c), rel=1e-12)
    if wp is not None:  # pre-warping: exact at the chosen frequency
        assert complex(Hd(np.exp(1j * wp * Ts))) == pytest.approx((1j * wp + a) / (1j * wp + b), rel=1e-12)


@pytest.mark.parametrize("Ts", [1e-3, 1e-2])
def test_discrete_mimo_controller_stabilises_the_2x2_plant(channel_designs, translation_plant, rotation_plant, Ts):
    dt, dr = channel_designs
    ctrl = discretise_controller(dt.K, dr.K, Ts, prewarp_hz=math.sqrt(0.4 * 3.0))
    # FMU convention: u = C x + D y realises -K
    Kd = tustin(-assemble_mimo(dt.K, dr.K), Ts, prewarp_hz=math.sqrt(0.4 * 3.0))
    assert np.allclose(ctrl.D, np.asarray(Kd.D))
    G = plant_mimo(translation_plant, rotation_plant)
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
    design = to_design_file(ctrl, {"translation": channel_provenance(dt), "rotation": channel_provenance(dr)})
    path = write_design_file(tmp_path / "controller.json", design)
    back = read_design_file(path)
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
    with pytest.raises(DesignFileError) as info:
        read_design_file(path)
    assert info.value.field == field
    assert repr(field) in str(info.value) and str(path) in str(info.value)


def test_good_design_file_reads(tmp_path):
    path = tmp_path / "good.json"
    path.write_text(json.dumps(_good_doc()))
    assert read_design_file(path).A.shape == (3, 3)
    (tmp_path / "broken.json").write_text("{not json")
    with pytest.raises(DesignFileError) as info:
        read_design_file(tmp_path / "broken.json")
    assert info.value.field == "<file>"


def test_a_design_file_that_is_not_utf8_names_the_file(tmp_path):
    path = tmp_path / "utf16.json"
    path.write_text(json.dumps(_good_doc()), encoding="utf-16")
    with pytest.raises(DesignFileError, match="is not UTF-8 text") as info:
        read_design_file(path)
    assert str(path) in str(info.value) and info.value.field == "<file>"


@pytest.mark.parametrize("A", [1.01 * np.eye(3), np.diag([0.5, 0.5, 1.0]),  # an integrator is not Schur-stable
                               np.array([[0.0, 2.0, 0.0], [-2.0, 0.0, 0.0], [0.0, 0.0, 0.1]])])
def test_a_design_whose_A_is_not_schur_stable_is_refused_unless_allowed(tmp_path, A):
    doc = _good_doc()
    doc["A"] = A.tolist()
    path = tmp_path / "unstable.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(DesignFileError, match=r"spectral radius [\d.]+ >= 1.*allow_unstable") as info:
        read_design_file(path)
    assert info.value.field == "A" and str(path) in str(info.value)
    doc["allow_unstable"] = True
    path.write_text(json.dumps(doc))
    design = read_design_file(path)
    assert design.allow_unstable
    back = read_design_file(write_design_file(tmp_path / "again.json", design))  # the permission is kept
    assert back.allow_unstable and np.array_equal(back.A, A)
    doc["allow_unstable"] = "yes"
    path.write_text(json.dumps(doc))
    with pytest.raises(DesignFileError) as info:
        read_design_file(path)
    assert info.value.field == "allow_unstable"


def test_readme_states_the_largest_controller_the_build_accepts():
    from pathlib import Path

    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")
    assert f"up to {MAX_STATES} states" in readme
    assert "up to 32 states" not in readme or MAX_STATES == 32
