"""Words for people and names made safe for a terminal (flexmodes.text)."""

from __future__ import annotations

import pytest

from flexmodes.text import joint_angles_text, plural, printable


@pytest.mark.parametrize(
    ("count", "text"), [(0, "0 values"), (1, "1 value"), (2, "2 values"), (11, "11 values")]
)
def test_plural(count: int, text: str) -> None:
    assert plural(count, "value") == text


def test_plural_with_an_irregular_noun() -> None:
    assert plural(2, "body", "bodies") == "2 bodies" and plural(1, "body", "bodies") == "1 body"


@pytest.mark.parametrize(
    ("n_links", "text"),
    [
        (1, "0 values"),
        (2, "1 value (theta_2)"),
        (3, "2 values (theta_2, theta_3)"),
        (5, "4 values (theta_2 ... theta_5)"),
    ],
)
def test_joint_angles_text(n_links: int, text: str) -> None:
    assert joint_angles_text(n_links) == text


# hostile names: ANSI colour and screen-clearing escapes, a newline that forges a second
# line, a carriage return that overwrites the first, a bidirectional override, a bell, DEL,
# a C1 control (CSI), a zero-width joiner and a line separator
HOSTILE = [
    ("arm\x1b[31mred\x1b[0m", "arm\\x1b[31mred\\x1b[0m"),
    ("arm\x1b[2J", "arm\\x1b[2J"),
    ("arm\nflexmodes: error: forged", "arm\\nflexmodes: error: forged"),
    ("arm\rover", "arm\\rover"),
    ("tab\there", "tab\\there"),
    ("abc\u202edcba", "abc\\u202edcba"),
    ("bell\x07", "bell\\x07"),
    ("del\x7f", "del\\x7f"),
    ("csi\x9b31m", "csi\\x9b31m"),
    ("zero\u200dwidth", "zero\\u200dwidth"),
    ("line\u2028sep", "line\\u2028sep"),
    ("nul\x00", "nul\\x00"),
]


@pytest.mark.parametrize(("name", "shown"), HOSTILE, ids=[repr(h[0]) for h in HOSTILE])
def test_printable_escapes_what_a_terminal_would_obey(name: str, shown: str) -> None:
    out = printable(name)
    assert out == shown
    assert out.isprintable()


@pytest.mark.parametrize(
    "name", ["two-link arm (paper)", "Träger α = 45°", "机械臂", "back\\slash", "a\u00a0b", ""]
)
def test_printable_leaves_ordinary_text_alone(name: str) -> None:
    assert printable(name) == name
