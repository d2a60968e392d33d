"""The one TOML reader of case and study files: only small regular UTF-8 files, one-line
refusals (a :class:`CaseError`) for everything else, never a hang or a traceback."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

from flexmodes.cases import load_case
from flexmodes.errors import CaseError
from flexmodes.tomlfile import MAX_BYTES, MAX_DEPTH, parse_toml, read_toml

CASE = Path(__file__).resolve().parents[2] / "cases" / "two_link_paper.toml"


def _refusal(path: Path) -> str:
    with pytest.raises(CaseError) as info:
        read_toml(path, kind="case file")
    message = str(info.value)
    assert "\n" not in message and message.startswith(str(path))
    return message


def test_a_fifo_is_refused_without_blocking(tmp_path: Path) -> None:
    fifo = tmp_path / "case.toml"
    os.mkfifo(fifo)
    assert "special file" in _refusal(fifo)


def test_a_link_to_a_device_is_refused_without_reading_it(tmp_path: Path) -> None:
    link = tmp_path / "case.toml"
    link.symlink_to("/dev/zero")
    assert "special file" in _refusal(link)


def test_a_directory_is_refused(tmp_path: Path) -> None:
    assert "a directory" in _refusal(tmp_path)


def test_the_byte_order_mark_is_named(tmp_path: Path) -> None:
    p = tmp_path / "bom.toml"
    p.write_bytes(b"\xef\xbb\xbf" + CASE.read_bytes())
    assert "byte-order mark" in _refusal(p)
    with pytest.raises(CaseError, match="byte-order mark"):
        parse_toml("\ufeffname = 'x'", source="<string>", kind="case file")


def test_a_byte_that_is_not_utf8_is_named_with_its_line(tmp_path: Path) -> None:
    p = tmp_path / "latin1.toml"
    p.write_bytes(b'name = "arm"\ndescription = "caf\xe9"\n')
    assert "0xE9 at line 2" in _refusal(p)


def test_an_oversized_file_is_refused_before_parsing(tmp_path: Path) -> None:
    p = tmp_path / "big.toml"
    p.write_bytes(b"#" * (MAX_BYTES + 1))
    assert f"at most {MAX_BYTES} bytes" in _refusal(p)


@pytest.mark.parametrize("opener", ["[", "{a = "])
def test_deep_nesting_is_refused_not_a_recursion_error(tmp_path: Path, opener: str) -> None:
    closer = "]" if opener == "[" else "}"
    for depth in (MAX_DEPTH + 1, 5000):
        p = tmp_path / f"deep{depth}.toml"
        p.write_text(f"x = {opener * depth}1{closer * depth}\n")
        assert "nested" in _refusal(p)


def test_a_valid_case_still_loads() -> None:
    assert load_case(CASE).n_links == 2


@pytest.mark.parametrize(
    "text",
    [
        "x" + ".a" * 3000 + " = 1\n",  # dotted keys nest without troubling the parser
        "[" + ".".join(["a"] * 3000) + "]\nx = 1\n",  # so do table headers
    ],
    ids=["dotted keys", "table header"],
)
def test_deep_dotted_keys_are_refused_not_a_recursion_error(tmp_path: Path, text: str) -> None:
    p = tmp_path / "dotted.toml"
    p.write_text(text)
    assert f"nested more than {MAX_DEPTH} levels deep" in _refusal(p)


def test_an_integer_too_long_to_convert_is_refused(tmp_path: Path) -> None:
    """TOML allows any number of digits; Python converts at most sys.get_int_max_str_digits()
    (4300) and raises ValueError beyond."""
    p = tmp_path / "digits.toml"
    p.write_text("x = " + "9" * (sys.get_int_max_str_digits() + 1) + "\n")
    assert f"an integer of more than {sys.get_int_max_str_digits()} digits" in _refusal(p)


def test_a_path_with_a_nul_byte_is_refused() -> None:
    with pytest.raises(CaseError, match="a path with a NUL byte"):
        read_toml("case\x00.toml", kind="case file")


def test_the_size_refusal_names_the_limit(tmp_path: Path) -> None:
    p = tmp_path / "big.toml"
    p.write_bytes(b"#" * (MAX_BYTES + 1))
    message = _refusal(p)
    assert message.endswith(f"allowed: a case file of at most {MAX_BYTES} bytes")
