"""Seeded random call sequences (fmubuild/c_tools/fmu_fuzz.c) against every FMU: 10^4 sequences
each, a third of them instantiated for Model Exchange; no crash, no hang, every refusal with a
message, no non-finite value with status OK, an Enumeration only within its items and never
truncated (FMI 3: Int64 access, Int32 refused).
benchmarks/fmu_fuzz.py runs 10^6 per FMU."""

from __future__ import annotations

import pytest

from sprayboom.fmubuild.harness import FmuBinary, run_fuzzer

MODELS = ("Track", "Tractor", "BoomPlant", "BoomController")
TARGETS = [(m, v) for m in MODELS for v in (2, 3)]
SEED = 20261215
SEQUENCES = 10_000


@pytest.mark.parametrize("model, version", TARGETS, ids=[f"{m}-fmi{v}" for m, v in TARGETS])
def test_random_call_sequences_never_crash_hang_or_refuse_silently(fmu, c_tools, tmp_path, model, version):
    binary = FmuBinary.unpack(fmu(model, version), tmp_path / "fmu")
    run = run_fuzzer(c_tools["fmu_fuzz"], binary, SEED, SEQUENCES, timeout=600)
    assert run.returncode == 0, f"exit {run.returncode}\n{run.stderr[-4000:]}"
    report = run.report
    assert report["sequences"] == SEQUENCES and report["violations"] == 0, run.stdout
    # the sequences reach what matters: steps, restored states, deserialized states, refusals
    assert report["steps_ok"] > SEQUENCES // 2, run.stdout
    # (fewer deserializations succeed since the Model Exchange calls share the sequences: about 1 %)
    assert report["restores_ok"] > SEQUENCES // 20 and report["deserialized_ok"] > SEQUENCES // 150, run.stdout
    assert report["error"] > report["calls"] // 10, run.stdout
    # a third of the sequences are Model Exchange ones, and they integrate and handle events
    assert SEQUENCES // 4 < report["me_sequences"] < SEQUENCES // 2, run.stdout
    assert report["me_steps_ok"] > SEQUENCES // 20 and report["me_events_ok"] > SEQUENCES // 5, run.stdout
    if any(v.kind == "enum" for v in binary.variables.values()):  # Track.track
        # values set and read back unchanged (none out of range accepted, none truncated) ...
        assert report["enum_round_trips"] > SEQUENCES // 1000, run.stdout
        # ... and in FMI 3 the Int32 functions refused it, naming its type
        assert (report["enum_int32_refused"] > SEQUENCES // 100) == (version == 3), run.stdout


def test_a_sequence_is_a_function_of_seed_and_index(fmu, c_tools, tmp_path):
    """Any failure is reproduced by running its sequence alone (fmu_fuzz ... SEED 1 INDEX)."""
    binary = FmuBinary.unpack(fmu("BoomPlant", 3), tmp_path / "fmu")
    whole = run_fuzzer(c_tools["fmu_fuzz"], binary, SEED, 40)
    parts = [run_fuzzer(c_tools["fmu_fuzz"], binary, SEED, 20, first) for first in (0, 20)]
    for key in ("calls", "ok", "error", "steps_ok", "restores_ok"):
        assert whole.report[key] == sum(p.report[key] for p in parts), key
    other = run_fuzzer(c_tools["fmu_fuzz"], binary, SEED + 1, 40)
    assert other.report["calls"] != whole.report["calls"] or other.report["ok"] != whole.report["ok"]
