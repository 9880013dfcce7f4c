"""BoomController FMU: the discrete state-space law, its sampling, clamp and switch, and the
design file that feeds the build."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import scipy.signal

from sprayboom.common.errors import FMUError
from sprayboom.cosim.component import Component
from sprayboom.fmubuild.build import build_model
from sprayboom.fmubuild.design_file import DesignFile, write_design_file
from sprayboom.build_command import main as build_main

VERSIONS = (2, 3)


def random_design(n_states: int, seed: int, Ts: float = 1e-3) -> DesignFile:
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(n_states, n_states))
    A *= 0.95 / max(abs(np.linalg.eigvals(A)))  # stable, spectral radius 0.95
    return DesignFile(Ts, A, rng.normal(size=(n_states, 2)), rng.normal(size=(2, n_states)),
                            rng.normal(size=(2, 2)), {"summary": f"random test design, seed {seed}"})


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """FMUs of three test designs: 5 states at 1 ms, 32 states, 4 states at Ts = 2 ms."""
    designs = {"five": random_design(5, 1), "big": random_design(32, 2), "slow": random_design(4, 3, Ts=2e-3)}
    out = {}
    for name, design in designs.items():
        folder = tmp_path_factory.mktemp(name)
        path = write_design_file(folder / "design.json", design)
        build_model("BoomController", folder, design_file=path)
        out[name] = (folder, design)
    return out


def run(path, y: np.ndarray, h: float, parameters=None, switch=None) -> np.ndarray:
    """Set y[k], read u[k], step h; optionally set `enabled` from switch[k] before each read."""
    with Component(path) as c:
        c.initialize(0.0, {"u_max": 1e9, **(parameters or {})})
        port_y, port_u = c.real_port(["a_left", "a_right"]), c.real_port(["u_left", "u_right"])
        u = np.empty_like(y)
        for k in range(y.shape[0]):
            if switch is not None:
                c.set_values({"enabled": bool(switch[k])})
            port_y.values[:] = y[k]
            port_y.write()
            port_u.read()
            u[k] = port_u.values
            c.do_step(k * h, h)
    return u


def dlsim(design: DesignFile, y: np.ndarray) -> np.ndarray:
    _, u, _ = scipy.signal.dlsim((design.A, design.B, design.C, design.D, design.Ts), y)
    return u


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("case", ["five", "big"])
def test_response_equals_dlsim(built, version, case):
    folder, design = built[case]
    rng = np.random.default_rng(11)
    n = 400
    signals = {"step": np.ones((n, 2)) * [1.0, -0.5],
               "impulse": np.vstack([[[1.0, 2.0]], np.zeros((n - 1, 2))]),
               "random": rng.normal(size=(n, 2))}
    for name, y in signals.items():
        u = run(folder / f"fmi{version}" / "BoomController.fmu", y, design.Ts)
        expected = dlsim(design, y)
        scale = max(1.0, np.abs(expected).max())
        assert np.abs(u - expected).max() <= 1e-12 * scale, name


@pytest.mark.parametrize("version", VERSIONS)
def test_sampled_at_ts_whatever_the_communication_step(built, version):
    folder, design = built["slow"]  # Ts = 2 ms
    path = folder / f"fmi{version}" / "BoomController.fmu"
    rng = np.random.default_rng(5)
    y = rng.normal(size=(200, 2))
    expected = dlsim(design, y)
    # 1 ms steps: the input is sampled every other point, the output held in between
    fine = run(path, np.repeat(y, 2, axis=0), 1e-3)
    np.testing.assert_allclose(fine[0::2], expected, rtol=0, atol=1e-12)
    np.testing.assert_allclose(fine[1::2], expected, rtol=0, atol=1e-12)
    # 4 ms steps (two samples per step, input held): dlsim of the held sequence, every other sample
    coarse = run(path, y[::2], 4e-3)
    np.testing.assert_allclose(coarse, dlsim(design, np.repeat(y[::2], 2, axis=0))[::2], rtol=0, atol=1e-12)
    # any other step: the samples on the 2 ms grid inside a step see the input held since the
    # step's start; a point between samples reads the output of the last one
    for h in (3e-3, 1.5e-3, 7e-3):
        n = 60
        u = run(path, y[:n], h)
        grid = np.arange(int(n * h / design.Ts) + 1)
        held = y[np.floor(grid * design.Ts / h + 1e-9).astype(int)]
        u_grid = dlsim(design, held)
        expected = u_grid[np.floor(np.arange(n) * h / design.Ts + 1e-9).astype(int)]
        np.testing.assert_allclose(u, expected, rtol=0, atol=1e-12, err_msg=f"h = {h}")


@pytest.mark.parametrize("version", VERSIONS)
def test_clamp_and_enabled_switch(built, version):
    folder, design = built["five"]
    path = folder / f"fmi{version}" / "BoomController.fmu"
    rng = np.random.default_rng(8)
    y = 10 * rng.normal(size=(300, 2))
    u = run(path, y, design.Ts, {"u_max": 0.5})
    assert np.abs(u).max() == pytest.approx(0.5)
    unclamped = dlsim(design, y)
    inside = np.abs(unclamped) < 0.5
    np.testing.assert_allclose(u[inside], unclamped[inside], atol=1e-12)  # the state is not affected
    # off for 100 samples: zero output; on again: as a fresh start from that sample
    switch = np.arange(300) >= 100
    u = run(path, y, design.Ts, switch=switch)
    assert np.all(u[:100] == 0.0)
    np.testing.assert_allclose(u[100:], dlsim(design, y[100:]), rtol=0, atol=1e-12)


@pytest.mark.parametrize("version", VERSIONS)
def test_matrices_are_visible_and_settable(built, version):
    folder, design = built["five"]
    path = folder / f"fmi{version}" / "BoomController.fmu"
    with Component(path) as c:
        names = set(c.variables)
        if version == 2:
            assert {"A[1,1]", "A[5,5]", "B[5,2]", "C[2,5]", "D[2,2]"} <= names
        else:
            assert {"A", "B", "C", "D"} <= names
    other = random_design(5, 99)
    values = ({f"{m}[{i + 1},{j + 1}]": getattr(other, m)[i, j] for m in "ABCD"
               for i in range(getattr(other, m).shape[0]) for j in range(getattr(other, m).shape[1])}
              if version == 2 else {m: getattr(other, m).ravel() for m in "ABCD"})
    y = np.random.default_rng(4).normal(size=(100, 2))
    np.testing.assert_allclose(run(path, y, other.Ts, values), dlsim(other, y), rtol=0, atol=1e-12)


def test_a_malformed_design_is_refused_naming_the_field(tmp_path, capsys):
    good = random_design(3, 7).to_document()
    cases = {
        "missing B": ({k: v for k, v in good.items() if k != "B"}, "'B' is missing"),
        "wrong C shape": ({**good, "C": [[1.0, 2.0, 3.0]] * 3}, "'C' has shape (3, 3), expected (2, 3)"),
        "non-finite": ({**good, "D": [[1.0, math.inf], [0.0, 0.0]]}, "'D' holds inf"),
        "bad Ts": ({**good, "Ts": 0}, "'Ts' must be a sample period > 0"),
        "inputs": ({**good, "inputs": ["a_front", "a_back"]}, "'inputs' must be ['a_left', 'a_right']"),
        "format": ({**good, "format": "other"}, "'format' must be"),
    }
    for name, (doc, message) in cases.items():
        path = tmp_path / f"{name}.json"
        path.write_text(json.dumps(doc))
        assert build_main(["--out", str(tmp_path / "out"), "--model", "BoomController",
                           "--controller", str(path)]) == 1, name
        err = capsys.readouterr().err
        assert str(path) in err and message in err, (name, err)
    path = tmp_path / "broken.json"
    path.write_text("{ not json")
    assert build_main(["--out", str(tmp_path / "out"), "--controller", str(path)]) == 1
    assert "not valid JSON" in capsys.readouterr().err
    assert not (tmp_path / "out" / "fmi2" / "BoomController.fmu").exists()


def test_build_says_which_design_it_used(tmp_path, capsys):
    assert build_main(["--out", str(tmp_path), "--model", "BoomController", "--fmi-version", "2"]) == 0
    assert "default_design.json (the committed default)" in capsys.readouterr().out
