"""The one reader of users' text and TOML files: UTF-8 with or without a byte-order mark, a named error for other
encodings, and typed getters that take no value of the wrong type (no bool("no"), no int(1.7))."""

from __future__ import annotations

import pytest

from vgt7sim.errors import StudyFileError
from vgt7sim.files import TomlTable, read_text, read_toml, toml_value


def test_utf8_with_or_without_a_bom_reads_and_other_encodings_are_named(tmp_path) -> None:
    plain, bom, latin = tmp_path / "a.toml", tmp_path / "b.toml", tmp_path / "c.toml"
    plain.write_bytes('[study]\nname = "Müller"\n'.encode())
    bom.write_bytes(b"\xef\xbb\xbf" + '[study]\nname = "Müller"\n'.encode())
    latin.write_bytes('[study]\nname = "Müller"\n'.encode("latin-1"))
    assert read_toml(plain, what="study file", error=StudyFileError).table("study").string("name") == "Müller"
    assert read_toml(bom, what="study file", error=StudyFileError).table("study").string("name") == "Müller"
    with pytest.raises(StudyFileError, match=r"c.toml is not UTF-8 text \(byte 17 is 0xfc\); save it as UTF-8"):
        read_text(latin, what="study file", error=StudyFileError)
    with pytest.raises(StudyFileError, match="is a directory, expected a file"):
        read_text(tmp_path, what="study file", error=StudyFileError)


@pytest.mark.parametrize(("getter", "value", "match"), [
    ("number", True, "x must be a finite number, got True"),
    ("number", "1", "x must be a finite number, got '1'"),
    ("number", float("inf"), "x must be a finite number, got inf"),
    ("integer", 1.7, "x must be an integer, got 1.7"),
    ("integer", 2.0, "x must be an integer, got 2.0"),
    ("integer", True, "x must be an integer, got True"),
    ("boolean", "no", "x must be true or false, got 'no'"),
    ("boolean", 1, "x must be true or false, got 1"),
    ("string", 5, "x must be a string, got 5"),
    ("strings", "cfc", r"x must be a list of strings"),
    ("strings", 5, r"x must be a list of strings"),
    ("vector", [1, "a"], "x must be a list of some finite numbers"),
    ("table", [1], "x must be a table"),
])
def test_a_value_of_the_wrong_type_is_named(getter, value, match) -> None:
    t = TomlTable({"x": value}, "study", StudyFileError, file="study file s.toml")
    with pytest.raises(StudyFileError, match=rf"study file s.toml: \[study\] {match}"):
        getattr(t, getter)("x")


def test_values_of_the_right_type_and_ranges() -> None:
    t = TomlTable({"n": 3, "f": 2.5, "b": False, "s": "x", "v": [1, 2.0, 3]}, "t", StudyFileError)
    assert t.number("n") == 3.0 and isinstance(t.number("n"), float) and t.integer("n") == 3
    assert t.boolean("b") is False and t.string("s") == "x" and t.vector("v", 3) == (1.0, 2.0, 3.0)
    assert t.number("missing", None) is None
    with pytest.raises(StudyFileError, match=r"n must be an integer in \[4, inf\], got 3"):
        t.integer("n", lower=4)
    with pytest.raises(StudyFileError, match=r"\[t\] needs 'missing'"):
        t.number("missing")
    with pytest.raises(StudyFileError, match=r"\[t\] has no key 'v'; valid: b, f, n, s"):
        t.check_keys({"n", "f", "b", "s"})
    assert toml_value("8") == 8 and toml_value("2.5") == 2.5 and toml_value("true") is True
    assert toml_value('"a b"') == "a b" and toml_value("reference") == "reference"
