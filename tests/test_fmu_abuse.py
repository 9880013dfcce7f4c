"""The abuse matrix: every FMU (4 models x FMI 2/3) driven through wrong call sequences, bad
values, bad steps, FMU states across modes and crafted serialized states, many instances and
threads. The rule everywhere: a bad call returns Error with a logged message (naming what was
wrong) and changes nothing; whatever is accepted runs to finite results; nothing crashes.

FMU states are in tests/test_fmu_abuse_states.py, Model Exchange in tests/test_fmu_abuse_me.py.
The raw driver (tests/fmi_raw.py) calls the C functions directly, so each status and message is
seen. tests/test_fmu_sanitizers.py runs this module again on FMUs built with AddressSanitizer
and UndefinedBehaviorSanitizer.
"""

from __future__ import annotations

import math
import threading

import numpy as np
import pytest

from tests.fmi_raw import ERROR, MODELS, OK, WARNING, Instance

H = 1e-3
#: amplitude of the sine each model's inputs get in drive() (inputs of the physical size)
AMPLITUDE = {"Tractor": 0.01, "BoomPlant": 0.01, "BoomController": 0.5, "Track": 0.0}
MAX_SUBSTEPS = 1e6  # FMU_MAX_SUBSTEPS, fmu_src/common/fmu_core.h


def kinds(version: int) -> tuple[str, ...]:
    """The kinds of value, one per pair of FMI functions (an Enumeration uses FMI 2's Integer ones)."""
    return ("real", "int", "bool", "string") + (("enum",) if version == 3 else ())


# ---------------------------------------------------------------------------------------------
# helpers
# ---------------------------------------------------------------------------------------------


def refused(inst: Instance, status: int, *words: str) -> None:
    """The call returned Error and logged a message (an error one) containing every word."""
    assert status == ERROR, f"status {status}, expected Error; log: {inst.text!r}"
    assert any(s == ERROR for s, _ in inst.recent), f"no error message logged: {inst.recent!r}"
    for w in words:
        assert w in inst.text, f"{w!r} not in {inst.text!r}"


def new(target, start_time: float = 0.0, **values) -> Instance:
    inst = target.instantiate()
    assert inst.handle, inst.text
    inst.initialize(start_time, **values)
    return inst


def set_inputs(inst: Instance, t: float) -> None:
    inputs = inst.fmu.vars("input", "real")
    if inputs:
        a = AMPLITUDE[inst.fmu.model]
        values = [a * math.sin(7.0 * t + k) for k in range(len(inputs))]
        assert inst.set("real", [v.vr for v in inputs], values) == OK, inst.text


def drive(inst: Instance, n: int, t0: float = 0.0, h: float = H) -> np.ndarray:
    """n steps from t0 with sine inputs set before each; the Real outputs after each step."""
    out = []
    for k in range(n):
        t = t0 + k * h
        set_inputs(inst, t)
        status = inst.do_step(t, h)
        assert status in (OK, WARNING), f"doStep({t}, {h}) -> {status}: {inst.text}"
        status, y = inst.outputs()
        assert status == OK and all(math.isfinite(x) for x in y), (status, y, inst.text)
        out.append(y)
    return np.array(out)


def fresh_reference(target, n: int, t0: float = 0.0, start_time: float = 0.0, **values) -> np.ndarray:
    ref = new(target, start_time, **values)
    try:
        if t0 > start_time:
            drive(ref, round((t0 - start_time) / H), start_time)
        return drive(ref, n, t0)
    finally:
        ref.free()


# ---------------------------------------------------------------------------------------------
# call sequences
# ---------------------------------------------------------------------------------------------


def test_calls_out_of_sequence_are_refused_and_lose_nothing(target):
    inst = target.instantiate()
    try:
        refused(inst, inst.do_step(0.0, H), "illegal call sequence")
        refused(inst, inst.exit_init(), "not allowed in state 'instantiated'")
        refused(inst, inst.terminate(), "illegal call sequence")
        refused(inst, inst.outputs()[0], "not allowed in state 'instantiated'")
        inst.initialize(0.0)
        refused(inst, inst.enter_init(), "not allowed in state 'step mode'")
        if target.version == 2:
            refused(inst, inst.setup(0.0), "fmi2SetupExperiment: not allowed")
        refused(inst, inst.exit_init(), "not allowed in state 'step mode'")
        first = drive(inst, 20)
        assert inst.terminate() == OK
        refused(inst, inst.do_step(0.02, H), "not allowed in state 'terminated'")
        refused(inst, inst.exit_init(), "not allowed in state 'terminated'")
        assert inst.outputs()[0] == OK  # getters stay allowed after terminate
        assert inst.reset() == OK
        inst.initialize(0.0)
        np.testing.assert_array_equal(drive(inst, 20), first)  # reset restored the start state
    finally:
        inst.free()


def test_null_arguments_are_refused_with_a_message(target):
    inst = new(target)
    try:
        for kind in kinds(target.version):
            f = getattr(target.f, f"fmi{target.version}Get{inst._NAMES[target.version][kind]}")
            args = (inst.handle, None, 3, None) + ((3,) if target.version == 3 else ())
            refused(inst, inst._call(f, *args), "NULL array for 3 value references")
            f = getattr(target.f, f"fmi{target.version}Set{inst._NAMES[target.version][kind]}")
            refused(inst, inst._call(f, *args), "NULL array for 3 value references")
        refused(inst, inst._call(inst._state_fn("get_state"), inst.handle, None), "FMU state argument is NULL")
        refused(inst, inst.set_state(None), "FMU state argument is NULL")
        refused(inst, inst.serialized_size(None)[0], "FMU state argument is NULL")
        refused(inst, inst._call(inst._state_fn("deserialize"), inst.handle, None, 10, None), "NULL buffer")
        status, state = inst.get_state()
        refused(inst, inst._call(inst._state_fn("serialize"), inst.handle, state, None, 10**6), "buffer argument is NULL")
        refused(inst, inst._call(inst._state_fn("size"), inst.handle, state, None), "size argument is NULL")
        assert inst.free_state(state) == OK and inst.free_state(None) == OK  # freeing nothing is fine
        drive(inst, 5)
    finally:
        inst.free()


def test_unknown_value_references_and_wrong_types_name_the_reference(target):
    inst = new(target)
    try:
        for kind in kinds(target.version):
            refused(inst, inst.get(kind, [999_999])[0], "valueReference 999999 is not a variable")
            refused(inst, inst.set(kind, [999_999], [0 if kind != "string" else ""]), "valueReference 999999")
        v = target.version
        real = target.vars(kind="real")[0]
        integer = "fmi2GetInteger" if v == 2 else "fmi3GetInt32"
        refused(inst, inst.get("int", [real.vr])[0], f"variable {real.name} (valueReference {real.vr}) is of type "
                                                     f"Float64, which {integer} does not access")
        if v == 3:
            refused(inst, inst.get("enum", [real.vr])[0], f"variable {real.name}", "which fmi3GetInt64 does not access")
        for e in target.vars(kind="enum"):  # FMI 2: Integer functions only; FMI 3: Int64 functions only
            wrong = [("real", 0.0)] + ([("int", 0)] if v == 3 else [])
            for kind, value in wrong:
                name = inst._NAMES[v][kind]
                refused(inst, inst.get(kind, [e.vr])[0], f"variable {e.name} (valueReference {e.vr}) is of type "
                                                         f"Enumeration, which fmi{v}Get{name} does not access")
                refused(inst, inst.set(kind, [e.vr], [value]), f"variable {e.name}", f"which fmi{v}Set{name} does not")
            status, value = inst.get("enum", [e.vr])
            assert status == OK and value == [int(e.start)], inst.text
        output = target.vars("output", "real")[0]
        refused(inst, inst.set("real", [output.vr], [0.0]), f"{output.name} is an output and cannot be set")
        if target.version == 3:
            status, values = inst.get("real", [0])  # the independent variable time (FMI 3.0 2.4.7.4)
            assert status == OK and values == [0.0], inst.text
            refused(inst, inst.set("real", [0], [1.0]), "valueReference 0 is the independent variable time")
            refused(inst, inst.get("real", [output.vr], n_values=5)[0], "nValues = 5")
        drive(inst, 5)
    finally:
        inst.free()


def test_fmi3_time_is_readable_in_every_mode_after_instantiation(raw_fmu):
    for model in MODELS:
        inst = raw_fmu(model, 3).instantiate()
        try:
            inst.setup(2.5)
            assert inst.enter_init() == OK
            assert inst.get("real", [0]) == (OK, [2.5]), inst.text
            assert inst.exit_init() == OK
            assert inst.do_step(2.5, 0.125) in (OK, WARNING)
            assert inst.get("real", [0]) == (OK, [2.625])
        finally:
            inst.free()


def test_instantiation_with_a_wrong_token_or_without_logger_or_resources(target):
    bad = target.instantiate(token="{00000000-0000-0000-0000-000000000000}")
    assert not bad.handle
    assert "does not match this build" in bad.text
    quiet = target.instantiate(logger=False)  # NULL logger: allowed (FMI 3), tolerated (FMI 2)
    assert quiet.handle
    assert quiet.do_step(0.0, H) == ERROR and quiet.setup(0.0) == OK
    quiet.free()
    no_resources = target.instantiate(resources=False)
    try:
        no_resources.setup(0.0)
        assert no_resources.enter_init() == OK
        status = no_resources.exit_init()
        if target.model == "Track":  # the built-in profiles are resources
            refused(no_resources, status, "the host gave no resource location")
        else:
            assert status == OK, no_resources.text
    finally:
        no_resources.free()


def test_debug_logging_names_an_unknown_category(target):
    inst = target.instantiate()
    try:
        refused(inst, inst.set_debug_logging(True, ["logEvents", "logNothing"]), "unknown log category 'logNothing'")
        assert inst.set_debug_logging(True, ["logEvents"]) == OK
        inst.initialize(0.0)
        assert any("mode:" in m for _, m in inst.log)
    finally:
        inst.free()


# ---------------------------------------------------------------------------------------------
# values
# ---------------------------------------------------------------------------------------------


def test_non_finite_values_are_refused_naming_the_variable_and_keep_the_old_value(target):
    inst = target.instantiate()
    try:
        inst.setup(0.0)
        assert inst.enter_init() == OK
        for v in target.vars(kind="real"):
            if v.causality in ("output", "local"):  # computed: states, derivatives, event indicators
                continue
            n = v.count if target.version == 3 else 1
            status, before = inst.get("real", [v.vr], n)
            for bad in (math.nan, math.inf, -math.inf):
                refused(inst, inst.set("real", [v.vr], [bad] * n), "is not a finite number", v.name)
            assert inst.get("real", [v.vr], n)[1] == before, v.name
        assert inst.exit_init() == OK
        drive(inst, 5)
    finally:
        inst.free()


def _extremes(v) -> list[float]:
    return [0.0, -1.0, 5e-324, 1e-300, 1e300, -1e300, v.min if v.min is not None else 1e-9,
            v.max if v.max is not None else 1e9]


def test_extreme_parameter_values_are_refused_or_run_to_finite_results(target):
    """Every Float64 parameter at zero, negative, subnormal, tiny, huge: refused with a message
    naming it (set or initialization), or 20 steps with finite outputs, or a doStep error with a
    message. Never status OK with a non-finite output, never a crash."""
    params = [v for v in target.vars("parameter", "real") if v.variability != "constant"]
    assert params or target.model == "Track"
    for v in params:
        for x in _extremes(v):
            inst = target.instantiate()
            try:
                inst.setup(0.0)
                inst.enter_init()
                n = v.count if target.version == 3 else 1
                status = inst.set("real", [v.vr], [x] * n)
                if status != OK:
                    refused(inst, status, v.name)
                    continue
                status = inst.exit_init()
                if status != OK:
                    refused(inst, status)
                    continue
                for k in range(20):
                    set_inputs(inst, k * H)
                    status = inst.do_step(k * H, H)
                    if status == ERROR:
                        refused(inst, status)
                        break
                    status, y = inst.outputs()
                    if status == ERROR:
                        refused(inst, status, "is not finite")
                        break
                    assert all(math.isfinite(a) for a in y), (v.name, x, y)
            finally:
                inst.free()


def test_huge_and_subnormal_inputs_give_finite_outputs_or_an_error(target):
    for v in target.vars("input", "real"):
        for x in (1e300, -1e300, 5e-324, 1e30):
            inst = new(target)
            try:
                assert inst.set("real", [v.vr], [x]) == OK, inst.text
                status = inst.do_step(0.0, H)
                if status == ERROR:
                    refused(inst, status, "non-finite")
                    assert inst.do_step(H, H) == ERROR  # the error state holds until reset
                    assert inst.reset() == OK
                    continue
                status, y = inst.outputs()
                if status == ERROR:
                    refused(inst, status, "is not finite")
                    continue
                assert all(math.isfinite(a) for a in y), (v.name, x, y)
            finally:
                inst.free()


def _integer_extremes(v, version: int) -> list[int]:
    """int32's extremes, -1, the range's ends and their neighbours; for an FMI 3 Enumeration
    (Int64) also values beyond int32, among them 2^32 + each item, which truncated to int32
    would be the item."""
    out = [-2**31, 2**31 - 1, -1]
    for end in (v.min, v.max):
        if end is not None:
            out += [int(end) - 1, int(end), int(end) + 1]
    if v.kind == "enum":
        out += [value for _, value in v.items]
        if version == 3:
            out += [2**31, -2**31 - 1, 2**63 - 1, -2**63] + [2**32 + value for _, value in v.items]
    wide = version == 3 and v.kind == "enum"
    return [x for x in dict.fromkeys(out) if wide or -2**31 <= x < 2**31]


def test_integer_boolean_and_string_extremes(target):
    """An Integer or Enumeration outside its range (an Enumeration: outside its items) is refused
    naming the variable and the value as given (an Int64 beyond int32 is not truncated), and the
    variable keeps its value; a value inside is stored as it is."""
    inst = target.instantiate()
    try:
        inst.setup(0.0)
        assert inst.enter_init() == OK
        if target.model == "Track":  # a profile, so that every track is a valid parameter set (getters check it)
            assert inst.set_values({"profile": str(target.resources / "track_smooth.csv")}) == OK, inst.text
        for v in target.vars(kind="int") + target.vars(kind="enum"):
            if v.causality == "output":
                continue
            items = {value for _, value in v.items}
            low = v.min if v.min is not None else -2**31
            high = v.max if v.max is not None else 2**31 - 1
            for x in _integer_extremes(v, target.version):
                _, (before,) = inst.get(v.kind, [v.vr])
                status = inst.set(v.kind, [v.vr], [x])
                if low <= x <= high and (v.kind != "enum" or x in items):
                    assert status == OK, inst.text
                    assert inst.get(v.kind, [v.vr]) == (OK, [x])
                else:
                    refused(inst, status, f"{v.name} = {x} is outside its range")
                    assert inst.get(v.kind, [v.vr]) == (OK, [before]), (v.name, x)
            assert inst.set(v.kind, [v.vr], [int(v.start)]) == OK
        for v in target.vars(kind="string"):
            refused(inst, inst.set("string", [v.vr], [None]), v.name, "NULL")
            refused(inst, inst.set("string", [v.vr], ["x" * 5000]), v.name, "at most 4095 are allowed")
            assert inst.set("string", [v.vr], ["\u00e9\u00e8 \xff"]) == OK
            assert inst.set("string", [v.vr], [v.start or ""]) == OK
        if target.version == 2:
            for v in target.vars(kind="bool"):
                if v.causality != "output":  # any non-zero fmi2Boolean is true
                    assert inst.set("bool", [v.vr], [7]) == OK and inst.get("bool", [v.vr]) == (OK, [True])
                    assert inst.set("bool", [v.vr], [v.start in (True, "true")]) == OK
        assert inst.exit_init() == OK
        drive(inst, 5)
    finally:
        inst.free()


def test_setting_an_input_to_its_current_value_changes_no_output(target):
    """Item 8 of issue 10: outputs are a function of state and inputs, whoever asks when."""
    inst = new(target)
    try:
        drive(inst, 50)
        for v in target.vars("input", "real"):
            before = inst.outputs()[1]
            status, (value,) = inst.get("real", [v.vr])
            assert inst.set("real", [v.vr], [value]) == OK
            after = inst.outputs()[1]
            changed = {o.name: (a, b) for o, a, b in zip(target.vars("output", "real"), before, after) if a != b}
            assert not changed, f"setting {v.name} to its value {value!r} changed {changed}"
    finally:
        inst.free()


# ---------------------------------------------------------------------------------------------
# steps and time
# ---------------------------------------------------------------------------------------------


#: bad communication steps and a word of their refusal (also run on the other platforms' builds:
#: tests/test_cross_platform.py)
BAD_STEPS = [
    (0.0, "must be a finite number > 0"), (-H, "must be a finite number > 0"),
    (math.nan, "must be a finite number > 0"), (math.inf, "must be a finite number > 0"),
    (5e-324, "below the time resolution"), (1e-14, "below the time resolution"),
    (1e300, "beyond the +-1e10 s"), (2e10, "beyond the +-1e10 s"),
]


@pytest.mark.parametrize("h, words", BAD_STEPS)
def test_bad_step_sizes_are_refused_and_lose_nothing(target, h, words):
    inst = new(target)
    try:
        drive(inst, 10)
        refused(inst, inst.do_step(10 * H, h), f"communicationStepSize" if "finite" in words else "", words)
        np.testing.assert_array_equal(drive(inst, 10, 10 * H), fresh_reference(target, 10, 10 * H))
    finally:
        inst.free()


def test_a_step_beyond_the_sub_step_or_sample_limit_is_refused_at_once(target):
    inst = new(target)
    try:
        status = inst.do_step(0.0, 1e7)  # 1e10 sub-steps of 1 ms, 5e10 of 0.2 ms, 1e10 samples
        if target.model == "Track":  # nothing to integrate or sample: any step is one evaluation
            assert status in (OK, WARNING), inst.text
        else:
            refused(inst, status, "one doStep takes at most 1000000", "use shorter communication steps")
            np.testing.assert_array_equal(drive(inst, 5), fresh_reference(target, 5))
    finally:
        inst.free()
    names = {"BoomPlant": "solver_step", "Tractor": "solver_step", "BoomController": "Ts"}
    if target.model in names:
        name = names[target.model]
        inst = target.instantiate()
        try:
            inst.setup(0.0)
            inst.enter_init()
            for tiny in (1e-300, 1e-12, 0.0):
                refused(inst, inst.set_values({name: tiny}), name)
            assert inst.set_values({name: 1e-6}) == OK  # the declared minimum
            assert inst.exit_init() == OK
            refused(inst, inst.do_step(0.0, 1.5 * MAX_SUBSTEPS * 1e-6), "use shorter communication steps")
            assert inst.do_step(0.0, 1e-4) in (OK, WARNING)
        finally:
            inst.free()


def test_a_wrong_communication_point_is_refused(target):
    inst = new(target)
    try:
        drive(inst, 3)
        for t in (0.0, 3 * H + 1e-6, math.nan, -math.inf):
            refused(inst, inst.do_step(t, H), "does not match the FMU time")
        np.testing.assert_array_equal(drive(inst, 5, 3 * H), fresh_reference(target, 5, 3 * H))
    finally:
        inst.free()


@pytest.mark.parametrize("start", [1e20, -1e20, 2e10, math.nan, math.inf])
def test_a_start_time_where_time_cannot_advance_is_refused(target, start):
    inst = target.instantiate()
    try:
        status = inst.setup(start)
        if target.version == 3:
            status = inst.enter_init()
        refused(inst, status, "startTime")
    finally:
        inst.free()


def test_a_late_start_time_steps_normally(target):
    inst = new(target, 1e9)
    try:
        drive(inst, 20, 1e9)
    finally:
        inst.free()


@pytest.mark.parametrize("h", [0.1, 1e-3, 0.007])
def test_the_fmu_clock_follows_hosts_that_multiply_and_hosts_that_accumulate(target, h):
    """The FMU starts each step at the host's communication point, so it never drifts from the
    host (the 24 h runs: benchmarks/fmu_24h.py). Here the two host styles part by several ulps."""
    for start in (0.0, 86_000.0):
        multiply, accumulate = new(target, start), new(target, start)
        try:
            t_acc = start
            parted = 0
            for k in range(400):
                t_mul = start + k * h
                parted += t_mul != t_acc
                for inst, t in ((multiply, t_mul), (accumulate, t_acc)):
                    set_inputs(inst, t - start)
                    assert inst.do_step(t, h) in (OK, WARNING), inst.text
                t_acc += h
            assert parted > 10  # the host clocks did part
            if target.version == 3:
                assert accumulate.get("real", [0])[1] == [t_acc]
                assert multiply.get("real", [0])[1] == [start + 399 * h + h]
        finally:
            multiply.free()
            accumulate.free()


def test_a_non_finite_controller_is_an_error_naming_the_controller(raw_fmu):
    """Issue 10 item 6: an unstable design diverges; the FMU stops with an error instead of
    passing NaN on with status OK."""
    for version in (2, 3):
        fmu = raw_fmu("BoomController", version)
        n = math.isqrt(fmu.variables["A"].count if version == 3 else sum(v.startswith("A[") for v in fmu.variables))
        unstable = (2.0 * np.eye(n)).ravel()
        values = {"A": unstable} if version == 3 else {f"A[{i + 1},{j + 1}]": unstable[i * n + j]
                                                        for i in range(n) for j in range(n)}
        inst = new(fmu, **values, u_max=1e308)
        try:
            for k in range(3000):
                assert inst.set("real", [fmu.variables["a_left"].vr], [1.0]) == OK
                status = inst.do_step(k * H, H)
                if status == ERROR:
                    refused(inst, status, "BoomController", "diverged")
                    break
                status, y = inst.outputs()
                if status == ERROR:
                    refused(inst, status, "BoomController")
                    break
                assert all(math.isfinite(a) for a in y)
            else:
                raise AssertionError("2 I never diverged in 3000 samples")
            assert inst.do_step(k * H, H) == ERROR  # stays in the error state until reset
            assert inst.reset() == OK
        finally:
            inst.free()


def test_boomplant_noise_sample_index_cannot_overflow(raw_fmu):
    """Issue 10 item 4: the noise sample index floor(t / noise_period) must fit its integer; a
    noise period too short for it is refused naming noise_period (BoomPlant/model.c)."""
    for version in (2, 3):
        inst = raw_fmu("BoomPlant", version).instantiate()
        try:
            inst.setup(0.0)
            inst.enter_init()
            status = inst.set_values({"noise_rms": 0.1, "noise_period": 1e-300})
            if status == OK:
                status = inst.exit_init()
            refused(inst, status, "noise_period")
        finally:
            inst.free()


# ---------------------------------------------------------------------------------------------
# many instances, threads
# ---------------------------------------------------------------------------------------------


def test_two_hundred_instances_are_independent(target):
    instances = [target.instantiate(f"i{k}") for k in range(200)]
    try:
        assert all(i.handle for i in instances)
        for i in instances:
            i.initialize(0.0)
        results = [[] for _ in instances]
        for k in range(10):  # interleaved, with a phase per instance
            for j, inst in enumerate(instances):
                inputs = target.vars("input", "real")
                if inputs:
                    value = AMPLITUDE[target.model] * math.sin(7.0 * k * H + j)
                    inst.set("real", [v.vr for v in inputs], [value] * len(inputs))
                assert inst.do_step(k * H, H) in (OK, WARNING)
                results[j].append(inst.outputs()[1])
        for j in (0, 57, 199):  # against a single instance given the same
            single = new(target)
            for k in range(10):
                inputs = target.vars("input", "real")
                if inputs:
                    value = AMPLITUDE[target.model] * math.sin(7.0 * k * H + j)
                    single.set("real", [v.vr for v in inputs], [value] * len(inputs))
                single.do_step(k * H, H)
                assert single.outputs()[1] == results[j][k]
            single.free()
    finally:
        for i in instances:
            i.free()


def test_instances_stepped_from_threads_match_sequential_runs(target):
    expected = fresh_reference(target, 1000)
    results, errors = {}, []

    def run(k):
        try:
            inst = new(target)
            results[k] = drive(inst, 1000)
            inst.free()
        except Exception as exc:  # reported below; a thread's exception is otherwise lost
            errors.append(exc)

    threads = [threading.Thread(target=run, args=(k,)) for k in range(6)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=300)
    assert not errors, errors
    for k in range(6):
        np.testing.assert_array_equal(results[k], expected)
