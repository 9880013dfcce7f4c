"""One profile grammar, two readers: the Python reader (sprayboom.models.profiles.read_profile_csv) and the
Track FMU's C reader are fed the same corpus and must accept the same files with the same values
(bit for bit) and refuse the same files naming the same line (the grammar: models/profiles.py)."""

from __future__ import annotations

import os
import re

import numpy as np
import pytest

from sprayboom.models.profiles import PROFILE_MAX_BYTES, ProfileError, read_profile_csv
from tests.fmi_raw import OK, SerializedState

H = b"distance,z_left,z_right\n"
ROWS = b"0,0,0\n1,0.5,-0.5\n"

#: name -> (file content, None for accepted or the line named in the refusal ("none": no line))
CORPUS: dict[str, tuple[bytes, int | str | None]] = {
    # accepted
    "plain": (H + b"0,0.001,-2e-3\n0.5,+.5,1E-3\n", None),
    "crlf_and_trailing_blanks": (b"distance,z_left,z_right\r\n0,1,2\r\n1,3,4\r\n\r\n \t \n\t\n", None),
    "no_final_newline": (H + b"0,0,0\n1,2,3", None),
    "cr_at_end_of_file": (H + b"0,0,0\n1,2,3\r", None),
    "number_forms": (H + b"-1,1.,.5\n+0,-0,0e0\n1E+2,1e-2,-.25E1\n", None),
    "field_of_65_characters": (H + b"0,0." + b"0" * 61 + b"1,1\n1,0,0\n", None),
    "field_of_400_digits": (H + b"0,0." + b"1" * 400 + b",0\n1,0,0\n", None),
    "subnormal": (H + b"0,1e-320,-4.9e-324\n1,2.2250738585072014e-308,0\n", None),
    "underflow_to_zero": (H + b"0,1e-400,-1e-400\n1,0,0\n", None),
    "largest_finite": (H + b"0,1.7976931348623157e308,-1.7976931348623157e308\n1,0,0\n", None),
    "rounding_halfway": (H + b"0,9007199254740993,0.1\n1,2.5e-1,0.30000000000000004441\n", None),
    # refused, with the line
    "empty": (b"", 1),
    "header_only": (H, 1),
    "one_row": (H + b"0,0,0\n", 2),
    "one_row_then_blanks": (H + b"0,0,0\n\n  \n", 4),
    "wrong_header": (b"distance,left,right\n" + ROWS, 1),
    "header_with_spaces": (b"distance, z_left, z_right\n" + ROWS, 1),
    "header_trailing_comma": (b"distance,z_left,z_right,\n" + ROWS, 1),
    "byte_order_mark": (b"\xef\xbb\xbf" + H + ROWS, 1),
    "nul_in_header": (b"distance,z_left\0,z_right\n" + ROWS, 1),
    "nul_in_row": (H + b"0,0,0\n1,0\0,0\n", 3),
    "nul_after_the_data": (H + ROWS + b"\n\0\n", 5),
    "nul_after_a_bad_row": (H + b"0,0,0\n1,x,0\n\0\n", 3),
    "two_columns": (H + b"0,0,0\n1,0\n", 3),
    "four_columns": (H + b"0,0,0,0\n1,0,0\n", 2),
    "trailing_comma": (H + b"0,0,0,\n1,0,0\n", 2),
    "empty_field": (H + b"0,0,0\n1,,0\n", 3),
    "nan": (H + b"0,0,0\n1,nan,0\n", 3),
    "inf": (H + b"0,0,-inf\n1,0,0\n", 2),
    "infinity": (H + b"0,0,0\n1,0,Infinity\n", 3),
    "overflow": (H + b"0,0,0\n1e999,0,0\n", 3),
    "overflow_of_a_long_field": (H + b"0," + b"9" * 400 + b"0" * 10 + b"e300,0\n1,0,0\n", 2),
    "exponent_without_digits": (H + b"0,1e,0\n1,0,0\n", 2),
    "exponent_alone": (H + b"0,e5,0\n1,0,0\n", 2),
    "point_alone": (H + b"0,.,0\n1,0,0\n", 2),
    "sign_alone": (H + b"0,+,0\n1,0,0\n", 2),
    "two_signs": (H + b"0,--1,0\n1,0,0\n", 2),
    "two_points": (H + b"0,1.2.3,0\n1,0,0\n", 2),
    "hex": (H + b"0,0x10,0\n1,0,0\n", 2),
    "hex_float": (H + b"0,0x1p3,0\n1,0,0\n", 2),
    "underscore": (H + b"0,1_000,0\n1,0,0\n", 2),
    "leading_space": (H + b"0, 1,0\n1,0,0\n", 2),
    "trailing_space": (H + b"0,1 ,0\n1,0,0\n", 2),
    "tab_in_field": (H + b"0,1\t,0\n1,0,0\n", 2),
    "cr_inside_a_line": (H + b"0,1\r2,0\n1,0,0\n", 2),
    "quoted": (H + b'0,0,0\n"1",0,0\n', 3),
    "decimal_comma_style": (H + b"0;0;0\n1;0;0\n", 2),
    "arabic_indic_digit": (H + "0,\u0663,0\n1,0,0\n".encode(), 2),
    "fullwidth_digit": (H + "0,\uff11,0\n1,0,0\n".encode(), 2),
    "latin1_byte": (H + b"0,0,0\n1,0\xb5,0\n", 3),
    "equal_distances": (H + b"0,0,0\n1,0,0\n1,0,0\n", 4),
    "decreasing": (H + b"0,0,0\n2,0,0\n1,0,0\n", 4),
    "blank_inside": (H + b"0,0,0\n\n1,0,0\n", 3),
    "blanks_inside_names_the_first": (H + b"0,0,0\n \n\t\n1,0,0\n", 3),
    "blank_before_the_first_row": (H + b"\n0,0,0\n1,0,0\n", 2),
    "comment": (H + b"# elevations\n0,0,0\n1,0,0\n", 2),
}

_C_LINE = re.compile(r"profile .*?: line (\d+): ")


def python_reader(path) -> tuple[np.ndarray | None, int | str | None]:
    """(rows, None) or (None, the line named; "none" when the refusal names none)."""
    try:
        p = read_profile_csv(path)
    except ProfileError as exc:
        return None, exc.line if exc.line is not None else "none"
    return np.column_stack([p.distance_m, p.z_left_m, p.z_right_m]), None


def c_reader(fmu, path) -> tuple[np.ndarray | None, int | str | None, str]:
    """The Track FMU's reader: the rows from its serialized state, or the line its message names."""
    inst = fmu.instantiate("grammar")
    try:
        assert inst.setup(0.0) == OK and inst.enter_init() == OK
        assert inst.set_values({"track": 0, "profile": str(path)}) == OK, inst.text
        if inst.exit_init() != OK:
            match = _C_LINE.search(inst.text)
            return None, int(match.group(1)) if match else "none", inst.text
        status, state = inst.get_state()
        status, blob = inst.serialize(state)
        inst.free_state(state)
        offset, size = SerializedState(bytearray(blob)).region("cache")
        data = np.frombuffer(blob[offset:offset + size], dtype=np.float64)
        n = int(np.frombuffer(blob[offset:offset + 8], dtype=np.uint64)[0])
        return data[1:].reshape(n, 3), None, ""
    finally:
        inst.free()


def _same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and a.tobytes() == b.tobytes()  # -0.0 and 0.0 differ


@pytest.mark.parametrize("version", (2, 3))
def test_both_readers_agree_on_the_corpus(raw_fmu, version, tmp_path):
    fmu = raw_fmu("Track", version)
    disagreements = []
    for name, (content, expected_line) in CORPUS.items():
        path = tmp_path / f"{name}.csv"
        path.write_bytes(content)
        rows_py, line_py = python_reader(path)
        rows_c, line_c, message = c_reader(fmu, path)
        if line_py != expected_line or line_c != expected_line:
            disagreements.append(f"{name}: expected line {expected_line}, Python {line_py}, C {line_c} ({message})")
        elif rows_py is not None and not _same_bits(rows_py, rows_c):
            disagreements.append(f"{name}: values differ: Python {rows_py.tolist()} C {rows_c.tolist()}")
    assert not disagreements, "\n".join(disagreements)


def test_accepted_values_are_the_correctly_rounded_doubles(tmp_path):
    path = tmp_path / "values.csv"
    path.write_bytes(CORPUS["subnormal"][0])
    rows, _ = python_reader(path)
    assert rows[0, 1] == 1e-320 and rows[0, 2] == -5e-324 and rows[1, 1] == 2.2250738585072014e-308
    path.write_bytes(CORPUS["underflow_to_zero"][0])
    rows, _ = python_reader(path)
    assert rows[0, 1] == 0.0 and np.signbit(rows[0, 2])
    path.write_bytes(CORPUS["rounding_halfway"][0])
    rows, _ = python_reader(path)
    assert rows[0, 1] == 9007199254740992.0 and rows[1, 2] == 0.30000000000000004


@pytest.mark.parametrize("version", (2, 3))
@pytest.mark.parametrize("kind", ["missing", "directory", "fifo", "too_large"])
def test_what_is_not_a_readable_profile_file_is_refused_by_both(raw_fmu, version, kind, tmp_path):
    path = tmp_path / f"{kind}.csv"
    words = {"missing": "No such file", "directory": "not a regular file (it is a directory)",
             "fifo": "not a regular file", "too_large": f"a profile has at most {PROFILE_MAX_BYTES}"}[kind]
    if kind == "directory":
        path.mkdir()
    elif kind == "fifo":
        os.mkfifo(path)  # opening it would block: both readers must look before they open
    elif kind == "too_large":
        with open(path, "wb") as f:
            f.truncate(PROFILE_MAX_BYTES + 1)  # sparse: costs no disk
    rows_py, line_py = python_reader(path)
    rows_c, line_c, message = c_reader(raw_fmu("Track", version), path)
    assert rows_py is None and rows_c is None and line_py == line_c == "none"
    assert words in message, message
    with pytest.raises(ProfileError, match=re.escape(words)):
        read_profile_csv(path)


@pytest.mark.parametrize("version", (2, 3))
def test_a_profile_at_the_size_limit_is_read(raw_fmu, version, tmp_path):
    # a valid profile of exactly PROFILE_MAX_BYTES would need 1 GiB of disk; the limit itself is
    # checked above; here a profile of 100 000 rows (several read blocks) reads the same in both
    d = (np.arange(100_000) * 0.05).tolist()
    z = np.sin(d).tolist()
    path = tmp_path / "long.csv"
    path.write_bytes(H + b"".join(f"{a!r},{b!r},{-b!r}\n".encode() for a, b in zip(d, z)))
    rows_py, _ = python_reader(path)
    rows_c, line_c, message = c_reader(raw_fmu("Track", version), path)
    assert line_c is None, message
    assert _same_bits(rows_py, rows_c)
