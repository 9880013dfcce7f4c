"""The abuse matrix, FMU states (tests/test_fmu_abuse.py has the rest): states restored across
modes, exact round trips and moves between instances, states passed by value to free, crafted
serialized states refused field by field with the instance kept as it was, the Track's profile
carried by its states. tests/test_fmu_sanitizers.py runs this module on sanitized builds too."""

from __future__ import annotations

import ctypes
import math
import struct

import numpy as np
import pytest

from tests.fmi_raw import OK, WARNING, Instance, SerializedState
from sprayboom.fmubuild.build import model_inputs
from tests.test_fmu_abuse import H, drive, fresh_reference, new, refused


def variable_offsets(model: str) -> tuple[dict[str, tuple[int, str, int, int]], int]:
    """name -> (offset in ModelVariables, type, element count, string capacity) and the struct's
    size, by the C layout rules of the generated struct (x86-64: natural alignment)."""
    align = {"Float64": 8, "Int32": 4, "Enumeration": 4, "Boolean": 1, "String": 1}  # Enumeration: int32_t
    size = {"Float64": 8, "Int32": 4, "Enumeration": 4, "Boolean": 1}
    offsets, offset = {}, 0
    for v in model_inputs(model).table.variables:
        offset = -(-offset // align[v.type]) * align[v.type]
        offsets[v.name] = (offset, v.type, v.count, v.capacity)
        offset += v.capacity if v.type == "String" else size[v.type] * v.count
    return offsets, -(-offset // 8) * 8


def serialized(inst: Instance) -> SerializedState:
    status, state = inst.get_state()
    assert status == OK, inst.text
    status, blob = inst.serialize(state)
    assert status == OK, inst.text
    assert inst.free_state(state) == OK
    return SerializedState(bytearray(blob))


def restore(inst: Instance, blob: bytes) -> int:
    """Deserialize and set; the status of the first call that is not OK (the state is freed)."""
    status, state = inst.deserialize(blob)
    if status != OK:
        return status
    status = inst.set_state(state)
    inst.free_state(state)
    return status


# ---------------------------------------------------------------------------------------------
# FMU states
# ---------------------------------------------------------------------------------------------

MODES = ("instantiated", "init", "step", "terminated")


def bring_to(inst: Instance, mode: str) -> float:
    """Put an instance (fresh or just reset) into `mode` deterministically; its time."""
    assert inst.setup(0.0) == OK
    if mode == "instantiated":
        return 0.0
    assert inst.enter_init() == OK
    if mode == "init":
        return 0.0
    assert inst.exit_init() == OK
    drive(inst, 20)
    if mode == "terminated":
        assert inst.terminate() == OK
    return 20 * H


def probe(inst: Instance, t: float) -> list:
    """A fixed sequence of calls whose statuses and outputs show the mode and the state."""
    record = []
    for call in ("do_step", "exit_init", "do_step", "outputs", "terminate", "do_step"):
        if call == "do_step":
            status = inst.do_step(t, H)
            if status in (OK, WARNING):
                t += H
            record.append(status)
        elif call == "outputs":
            status, y = inst.outputs()
            record.append((status, y if status == OK else None))
        else:
            record.append(getattr(inst, call)())
    return record


@pytest.mark.parametrize("captured", MODES)
def test_restoring_a_state_restores_its_mode(target, captured):
    """Issue 10 item 3: set or deserialize a state taken in any mode into an instance in any
    mode; the instance then behaves as the one the state was taken from."""
    reference = target.instantiate()
    t = bring_to(reference, captured)
    blob = serialized(reference).bytes()
    expected = probe(reference, t)
    reference.free()
    for current in MODES:
        inst = target.instantiate()
        try:
            bring_to(inst, captured)
            status, state = inst.get_state()
            assert inst.reset() == OK
            bring_to(inst, current)
            assert inst.set_state(state) == OK, inst.text
            assert probe(inst, t) == expected, (captured, current, "set")
            assert inst.free_state(state) == OK
            other = target.instantiate()
            bring_to(other, current)
            assert restore(other, blob) == OK, other.text
            assert probe(other, t) == expected, (captured, current, "deserialized")
            other.free()
        finally:
            inst.free()


def test_state_round_trips_are_exact_and_move_between_instances(target):
    inst = new(target)
    try:
        drive(inst, 50)
        status, state = inst.get_state()
        blob = serialized(inst).bytes()
        after = drive(inst, 50, 50 * H)
        assert inst.set_state(state) == OK
        np.testing.assert_array_equal(drive(inst, 50, 50 * H), after)
        other = target.instantiate()
        assert restore(other, blob) == OK, other.text
        np.testing.assert_array_equal(drive(other, 50, 50 * H), after)
        refused(other, other.set_state(state), "not a live FMU state of this instance")
        refused(other, other.free_state(state), "not a live FMU state of this instance")
        junk = ctypes.create_string_buffer(64)  # readable memory that is no state
        refused(other, other.set_state(ctypes.addressof(junk)), "not a live FMU state")
        other.free()
        status, again = inst.get_state(into=state)  # overwrite a state of this instance
        assert status == OK and again == state
        assert inst.free_state(state) == OK
    finally:
        inst.free()


def _crafted(target, base: SerializedState | None = None) -> dict[str, tuple[bytes, str]]:
    """name -> (a damaged serialized state, a word its refusal names), from a state in step mode
    (``base``, or one taken after 30 steps of ``target``)."""
    if base is None:
        inst = new(target)
        drive(inst, 30)
        base = serialized(inst)
        inst.free()
    offsets, size = variable_offsets(target.model)
    assert base.header()["variables_size"] == size  # the layout computed here is the C one
    out: dict[str, tuple[bytes, str]] = {}

    def add(name, word, edit):
        s = SerializedState(bytearray(base.data))
        edit(s)
        out[name] = (s.bytes(), word)

    blob = base.bytes()
    out["empty"] = (b"", "fewer than its")
    out["truncated"] = (blob[:-1], "serialized state has")
    out["extended"] = (blob + b"\0", "serialized state has")
    out["header only"] = (blob[:120], "serialized state has")
    add("magic", "not written by this build", lambda s: s.put(0, b"NOTOURS\0"))
    add("format version", "not written by this build", lambda s: s.set_header(format_version=1))
    add("token", "not written by this build", lambda s: s.set_header(token=b"{0}"))
    add("snapshot size", "layout does not match", lambda s: s.set_header(snapshot_size=8))
    add("variables offset", "layout does not match", lambda s: s.set_header(variables_offset=0))
    add("model state size", "layout does not match", lambda s: s.set_header(model_state_size=1))
    add("cache size", "serialized state has", lambda s: s.set_header(cache_size=s.header()["cache_size"] + 8))
    for mode in (0, 3, 7, 128, 2**31):
        add(f"mode {mode}", "is not a mode", lambda s, m=mode: s.set_header(mode=m))
    # a co-simulation instance's state claiming Model Exchange's event or continuous-time mode
    for mode in (32, 64):
        add(f"mode {mode} (Model Exchange)", "cannot be used by a co-simulation instance",
            lambda s, m=mode: s.set_header(mode=m))
    for count in (math.nan, -1.0, 0.5, 1e300):
        add(f"samples done {count}", "count of sample instants", lambda s, c=count: s.set_core(samples_done=c))
    add("step mode never initialized", "never initialized",
        lambda s: s.put(s.region("core")[0] + 32, b"\0"))
    add("initialized flag 2", "not a Boolean", lambda s: s.put(s.region("core")[0] + 32, b"\2"))
    add("outputs flag 255", "not a Boolean", lambda s: s.put(s.region("core")[0] + 33, b"\xff"))
    for field, value in (("time", math.nan), ("time", 1e20), ("time", -math.inf), ("start_time", math.nan),
                         ("input_time", math.inf), ("time", -1.0), ("input_time", 5.0)):
        add(f"{field} {value}", "time", lambda s, f=field, x=value: s.set_core(**{f: x}))
    for wait in (math.nan, -1.0, 7.0, math.inf):
        add(f"sample wait {wait}", "next sample instant",
            lambda s, w=wait: s.set_core(sample_wait=w))
    for field, value in (("elapsed", math.nan), ("elapsed", -1e-3), ("elapsed", 1e6), ("elapsed_lo", 1.0),
                         ("elapsed_lo", math.inf)):
        add(f"clock {field} {value}", "the FMU's clock", lambda s, f=field, x=value: s.set_core(**{f: x}))
    var_base = base.region("variables")[0]
    for name, (offset, vtype, count, capacity) in offsets.items():
        where = var_base + offset
        if vtype == "Float64":
            add(f"{name} NaN", name, lambda s, w=where: s.put(w, struct.pack("<d", math.nan)))
            add(f"{name} last element inf", name,
                lambda s, w=where + 8 * (count - 1): s.put(w, struct.pack("<d", math.inf)))
        elif vtype in ("Int32", "Enumeration"):  # outside the declared range or the items (track = 7000000: the audit's crash)
            v = target.variables[name]
            for bad in ([int(v.max) + 1, 7_000_000] if v.max is not None else []) + \
                       ([int(v.min) - 1, -2**31] if v.min is not None else []):
                add(f"{name} = {bad}", name, lambda s, w=where, b=bad: s.put(w, struct.pack("<i", b)))
        elif vtype == "Boolean":
            add(f"{name} byte 2", name, lambda s, w=where: s.put(w, b"\2"))
        else:
            add(f"{name} unterminated", name, lambda s, w=where, c=capacity: s.put(w, b"a" * c))
    states_at, states_size = base.region("states")
    if states_size:
        add("continuous state NaN", "continuous state", lambda s: s.put(states_at + 8, struct.pack("<d", math.nan)))
    cache_at, cache_size = base.region("cache")
    if cache_size:  # the Track's profile
        add("profile removed", "carries no profile",
            lambda s: (s.set_header(cache_size=0), s.data.__delitem__(slice(cache_at, None))))
        add("profile row count", "row count", lambda s: s.put(cache_at, struct.pack("<Q", 10**12)))
        add("profile NaN", "holds nan", lambda s: s.put(cache_at + 8 + 8 * 4, struct.pack("<d", math.nan)))
        add("profile decreasing", "do not increase", lambda s: s.put(cache_at + 8 + 24, struct.pack("<d", -1.0)))
    else:
        def with_data(s):
            s.set_header(cache_size=24)
            s.data.extend(b"\0" * 24)
        add("model data for a model without", "carries model data", with_data)
    return out


def test_a_state_passed_by_value_to_free_is_freed_with_a_message(target):
    """The Reference-FMUs' fmusim passes the state itself to Free (it writes its state files so)."""
    inst = new(target)
    try:
        drive(inst, 20)
        status, state = inst.get_state()
        assert status == OK
        by_value = ctypes.cast(state, ctypes.POINTER(ctypes.c_void_p))
        assert inst._call(inst._state_fn("free_state"), inst.handle, by_value) == OK, inst.text
        assert "instead of a pointer to it" in inst.text
        refused(inst, inst.set_state(state), "not a live FMU state")  # it is gone; compared, never read
        _, kept = inst.get_state()  # the instance goes on as before
        drive(inst, 20, 20 * H)
        assert inst.free_state(kept) == OK
    finally:
        inst.free()


def test_crafted_serialized_states_are_refused_and_the_instance_keeps_its_state(target):
    """Issue 10 items 1 and 2: every field of a deserialized state is checked before use; a
    refused state changes nothing, the instance goes on as before."""
    crafted = _crafted(target)
    inst = new(target)
    try:
        drive(inst, 10)
        accepted = []
        for name, (blob, word) in crafted.items():
            status, state = inst.deserialize(blob)
            if status == OK:
                accepted.append(name)
                inst.free_state(state)
                continue
            refused(inst, status, word)
            assert state is None
        assert not accepted, f"{target.model} accepted crafted states: {accepted}"
        np.testing.assert_array_equal(drive(inst, 20, 10 * H), fresh_reference(target, 20, 10 * H))
    finally:
        inst.free()


def test_a_crafted_model_state_is_refused(target):
    """The model's own part of a state (ModelState: flags, derived values) is checked by its
    check_state hook: bytes 0xff everywhere (NaN doubles, Booleans 255, flags all set) are no
    state the model can be in."""
    inst = new(target)
    try:
        drive(inst, 10)
        s = serialized(inst)
        at, size = s.region("model_state")
        s.put(at, b"\xff" * size)
        status, state = inst.deserialize(s.bytes())
        if status == OK:
            inst.free_state(state)
        refused(inst, status, "is refused")
    finally:
        inst.free()


def test_a_track_state_carries_its_profile(raw_fmu, tmp_path):
    """Issue 10 items 1 and 7: the profile is in the state; a deleted or changed file changes
    nothing restored, and the restore does not read the file."""
    d = np.arange(0.0, 20.01, 0.25).tolist()
    rows = "".join(f"{a!r},{0.01 * math.sin(a)!r},{-0.02 * math.cos(a)!r}\n" for a in d)
    for version in (2, 3):
        path = tmp_path / f"profile{version}.csv"
        path.write_text("distance,z_left,z_right\n" + rows)
        fmu = raw_fmu("Track", version)
        inst = new(fmu, track=0, profile=str(path))
        drive(inst, 100)
        status, state = inst.get_state()
        blob = serialized(inst).bytes()
        after = drive(inst, 100, 0.1)
        path.unlink()
        assert inst.set_state(state) == OK, inst.text
        np.testing.assert_array_equal(drive(inst, 100, 0.1), after)
        path.write_text("distance,z_left,z_right\n0,1,1\n30,1,1\n")  # another profile at the same path
        other = fmu.instantiate()
        assert restore(other, blob) == OK, other.text
        np.testing.assert_array_equal(drive(other, 100, 0.1), after)
        path.unlink()
        path.mkdir()  # a directory as profile path: refused, with the reason
        assert other.reset() == OK
        other.setup(0.0)
        other.enter_init()
        other.set_values({"track": 0, "profile": str(path)})
        refused(other, other.exit_init(), "not a regular file (it is a directory)")
        other.free()
        inst.free_state(state)
        inst.free()
        path.rmdir()


