"""The C stepping kernel built with -fsanitize=address,undefined runs the closed loop, the
converting and recording paths and a failing run with no finding (the sanitizer runtime is
preloaded into a fresh Python, whose heap it then watches: the signal vector, the recording
buffer and the tables the kernel reads and writes are numpy arrays on that heap)."""

from __future__ import annotations

import textwrap

import pytest

from tests.sanitizers import instrumented, run_clean

SCRIPT = textwrap.dedent('''
    import sys
    from pathlib import Path
    import numpy as np
    from sprayboom.common.errors import FMUError
    from sprayboom.cosim.master import simulate_system
    from sprayboom.cosim.system import Connection, System
    from sprayboom.models.suspension import boom_suspension

    fmu_dir = Path(sys.argv[1])
    for version in (2, 3):
        for scheme in ("gauss-seidel", "jacobi"):
            system = boom_suspension(fmu_dir, version)
            r = simulate_system(system, 1.0, 1e-3, scheme=scheme, engine="c", progress=False, output_interval=7e-3)
            assert np.isfinite(r["BoomPlant.tip_left"]).all()
        s = boom_suspension(fmu_dir, version, controller_enabled=False)
        inputs = {"time": [0.0, 1.0], "BoomPlant.u_right": [0.0, 0.01]}
        converted = System(s.name, s.components, tuple(c for c in s.connections if c.target_component != "BoomPlant"
                                                      or c.target_variable.endswith("_mount"))
                           + (Connection("Track.distance", "BoomPlant.u_left", 1e308),))
        try:
            with np.errstate(over="ignore"):
                simulate_system(converted, 3.0, 1e-3, engine="c", inputs=inputs, progress=False)
            raise SystemExit("the overflowing set did not fail")
        except FMUError as exc:
            assert "u_left = inf is not a finite number" in str(exc)
    print("clean")
''')


@pytest.mark.slow
def test_the_kernel_has_no_sanitizer_finding(fmu_dir, tmp_path):
    run_clean(SCRIPT, [str(fmu_dir)], SPRAYBOOM_CACHE=str(tmp_path / "cache"))
    built = list((tmp_path / "cache" / "kernel").glob("*/step_loop.so"))
    assert len(built) == 1  # the sanitized build, apart from the normal one
    assert instrumented(built[0])
