"""The FMI layer's Enumeration access (Track.track: FMI 2 Integer, FMI 3 Int64 functions) built
with -fsanitize=address,undefined: good and bad values, wrong-type calls and a short run have no
finding (the sanitizer runtime is preloaded into a fresh Python that loads the sanitized FMUs)."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import zipfile

import pytest

from tests.sanitizers import FLAGS, ROOT, gcc_and_runtime, instrumented, run_clean

SCRIPT = textwrap.dedent('''
    import sys
    from fmpy.fmi1 import FMICallException
    from sprayboom.cosim.component import Component

    for version in (2, 3):
        with Component(f"{sys.argv[1]}/fmi{version}/Track.fmu") as c:
            f, vr = c.fmu, [c.variable("track").value_reference]
            setter = f.setInteger if version == 2 else f.setInt64
            for value in (-1, 3, 2**31, -2**31 - 1) if version == 3 else (-1, 3, 2**31 - 1, -2**31):
                try:
                    setter(vr, [value])
                    raise SystemExit(f"track = {value} was accepted")
                except FMICallException:
                    pass
            for wrong in ((lambda: f.setReal(vr, [1.0])) if version == 2 else (lambda: f.setInt32(vr, [1])),
                          (lambda: f.getReal(vr)) if version == 2 else (lambda: f.getInt32(vr))):
                try:
                    wrong()
                    raise SystemExit("a wrong-type call was accepted")
                except FMICallException:
                    pass
            c.set_values({"track": "smooth"})
            c.enter_initialization(0.0)
            assert c.get_values(["track"]) == [1]
            c.exit_initialization()
            for k in range(200):
                c.do_step(k * 1e-3, 1e-3)
            c.terminate()
    print("clean")
''')


@pytest.mark.slow
def test_enumeration_access_has_no_sanitizer_finding(tmp_path):
    cc, _ = gcc_and_runtime()
    build = subprocess.run([sys.executable, str(ROOT / "build_fmu.py"), "--out", str(tmp_path), "--model", "Track"],
                           capture_output=True, text=True, cwd=ROOT,
                           env={**os.environ, "CC": cc, "SPRAYBOOM_EXTRA_CFLAGS": FLAGS})
    assert build.returncode == 0, build.stderr
    with zipfile.ZipFile(tmp_path / "fmi3" / "Track.fmu") as z:  # the FMUs are the sanitized build
        z.extract("binaries/x86_64-linux/Track.so", tmp_path / "x")
    assert instrumented(tmp_path / "x" / "binaries/x86_64-linux/Track.so")
    run_clean(SCRIPT, [str(tmp_path)])
