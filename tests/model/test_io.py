"""Strict JSON's errors: every syntax error names its line and column and, where it can, the field."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from finegrain.model import NetworkError, parse_json

PAPER = Path(__file__).resolve().parents[2] / "networks" / "paper.json"


def _paper_text() -> str:
    """The paper's network as indented text, its links last."""
    data = json.loads(PAPER.read_text())
    return json.dumps({k: v for k, v in data.items() if k != "links"} | {"links": data["links"]}, indent=2)


def _at(text: str, needle: str, nth: int = 0, after: str = "") -> tuple[int, int]:
    """Line and column (1-based) of the ``nth`` occurrence of ``needle`` (after ``after``)."""
    pos = text.index(after) if after else -1
    for _ in range(nth + 1):
        pos = text.index(needle, pos + 1)
    return text.count("\n", 0, pos) + 1, pos - text.rfind("\n", 0, pos)


def _only_problem(text: str) -> str:
    with pytest.raises(NetworkError) as err:
        parse_json(text)
    assert len(err.value.lines()) == 1
    return err.value.lines()[0]


def _replace_nth(text: str, old: str, new: str, nth: int, after: str = "") -> str:
    pos = text.index(after) if after else -1
    for _ in range(nth + 1):
        pos = text.index(old, pos + 1)
    return text[:pos] + new + text[pos + len(old):]


@pytest.mark.parametrize("literal", ["NaN", "Infinity", "-Infinity"])
def test_a_non_finite_literal_names_its_field_line_and_column(literal):
    text = _paper_text()
    weight = '"weight": '
    first = text.index(weight)
    value_end = min(text.index(",", first), text.index("\n", first))
    text = text[:first + len(weight)] + literal + text[value_end:]
    line, column = _at(text, literal)
    assert _only_problem(text) == (f"links[0].weight: the file is not valid JSON: {literal} is not a number in JSON "
                                   f"at line {line} column {column}")


def test_a_literal_nested_deep_and_one_inside_a_string():
    text = '{\n  "name": "NaN and Infinity",\n  "units": [{}, {"output": {"points": [[0, 1], [1, Infinity]]}}]\n}'
    line, column = _at(text, "Infinity", 1)
    assert (line, column) == (3, 52)
    assert _only_problem(text) == ("units[1].output.points[1][1]: the file is not valid JSON: Infinity is not a "
                                   "number in JSON at line 3 column 52")


def test_a_repeated_key_names_the_second_one():
    text = _replace_nth(_paper_text(), '"id": ', '"id": "again", "id": ', 3, after='"units": [')
    line, column = _at(text, '"id": ', 4, after='"units": [')
    assert _only_problem(text) == (f"units[3].id: the file is not valid JSON: key 'id' appears twice in one object "
                                   f"at line {line} column {column}")


def test_a_trailing_comma_names_the_array_or_object_it_is_in():
    text = _paper_text()
    end = text.rindex("]")  # the links array closes last
    text = text[:end].rstrip() + ",\n  " + text[end:]
    line, column = _at(text, "]", text.count("]") - 1)
    assert _only_problem(text) == (f"links: the file is not JSON: a comma before ']' (trailing commas are not "
                                   f"JSON) at line {line} column {column}")
    text = '{"units": [{"id": "a", "meta": {"x": 1,\n}}]}'
    assert _only_problem(text) == ("units[0].meta: the file is not JSON: a comma before '}' (trailing commas are not "
                                   "JSON) at line 2 column 1")


@pytest.mark.parametrize("text, expected", [
    ('{"units": [{"id": "a" "gain": 1}]}', "units[0].id: the file is not JSON: Expecting ',' delimiter at line 1 "
                                           "column 23"),
    ('{"units": [{"id": tru}]}', "units[0].id: the file is not JSON: Expecting value at line 1 column 19"),
    ('{"a": 1}\n}', "the file is not JSON: Extra data at line 2 column 1"),
    ('{"a": "\\q"}', "a: the file is not JSON: Invalid \\escape at line 1 column 8"),
])
def test_other_syntax_errors_name_line_column_and_field(text, expected):
    assert _only_problem(text) == expected


def test_bytes_that_are_not_utf8_name_their_line_and_column():
    with pytest.raises(NetworkError, match=r"at byte 16, line 2 column 8\)"):
        parse_json(b'{"a": 1,\n "b": "\xff"}')


def test_a_big_file_names_the_field_through_the_cli(tmp_path):
    data = json.loads(PAPER.read_text())
    data["links"] = data["links"] * 80  # about 2 MB of text; the link is near the end
    text = _replace_nth(json.dumps(data, indent=2), '"weight": ', '"weight": NaN, "was": ', len(data["links"]) - 3)
    f = tmp_path / "big.json"
    f.write_text(text)
    r = subprocess.run([sys.executable, "-m", "finegrain", "validate", str(f)], capture_output=True, text=True)
    assert r.returncode == 1 and r.stdout == ""
    line, column = _at(text, "NaN")
    assert r.stderr == (f"error: {f}: links[{len(data['links']) - 3}].weight: the file is not valid JSON: NaN is not "
                        f"a number in JSON at line {line} column {column}\n")


def test_nesting_too_deep_for_the_parser_is_an_error_not_a_crash():
    text = '{"a": "[[[", "b": ' + "[" * 5000 + "]" * 5000 + "}"
    assert _only_problem(text) == "the file nests arrays and objects too deeply (5001 levels at line 1 column 5018)"
