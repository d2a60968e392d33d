"""Words for people: counts with their plural, ranges of joint angles, and names made safe for
a terminal.

Names are data: a case ``name`` (or a file name) may hold ANSI escapes, newlines or
bidirectional overrides. :func:`printable` escapes every such character, so that what
``flexmodes`` prints is one line per message and cannot move the cursor, recolour the
terminal or forge a line of output.
"""

from __future__ import annotations

import unicodedata

# the Unicode categories that a terminal does not show as a glyph: control characters (C0,
# DEL, C1, including ESC), format characters (bidirectional overrides, zero-width joiners),
# line and paragraph separators, surrogates, private use and unassigned code points
_HIDDEN_CATEGORIES = frozenset({"Cc", "Cf", "Cs", "Co", "Cn", "Zl", "Zp"})
_SHORT_ESCAPES = {"\n": "\\n", "\r": "\\r", "\t": "\\t"}


def plural(count: int, noun: str, plural_noun: str | None = None) -> str:
    """``count`` with ``noun`` in the right number: "1 value", "2 values", "0 values".

    Parameters
    ----------
    count : int
    noun : str
        The singular.
    plural_noun : str, optional
        The plural, when it is not ``noun + "s"``.
    """
    word = noun if count == 1 else (plural_noun or noun + "s")
    return f"{count} {word}"


def joint_angles_text(n_links: int) -> str:
    """The joint angles ``--angles`` sets on an ``n_links``-link arm, for messages.

    "1 value (theta_2)", "2 values (theta_2, theta_3)", "4 values (theta_2 ... theta_5)";
    "0 values" for a 1-link arm.
    """
    count = n_links - 1
    if count < 1:
        return plural(0, "value")
    if count == 1:
        names = "theta_2"
    elif count == 2:
        names = "theta_2, theta_3"
    else:
        names = f"theta_2 ... theta_{n_links}"
    return f"{plural(count, 'value')} ({names})"


def printable(text: str) -> str:
    """``text`` with every character a terminal would not show as a glyph escaped.

    Newline, carriage return and tab become ``\\n``, ``\\r``, ``\\t``; every other control,
    format or separator character becomes ``\\xNN``, ``\\uNNNN`` or ``\\UNNNNNNNN``; a
    backslash stays a backslash. Printable text, accented letters and other scripts are
    unchanged.

    Examples
    --------
    >>> printable("arm\\x1b[31m red\\nfake line")
    'arm\\\\x1b[31m red\\\\nfake line'
    """
    if text.isprintable():
        return text
    out = []
    for ch in text:
        if ch == " " or unicodedata.category(ch) not in _HIDDEN_CATEGORIES:
            out.append(ch)
        elif ch in _SHORT_ESCAPES:
            out.append(_SHORT_ESCAPES[ch])
        else:
            code = ord(ch)
            if code < 0x100:
                out.append(f"\\x{code:02x}")
            elif code < 0x10000:
                out.append(f"\\u{code:04x}")
            else:
                out.append(f"\\U{code:08x}")
    return "".join(out)
