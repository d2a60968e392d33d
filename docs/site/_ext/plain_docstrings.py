"""Show the project's plain-text formulas in docstrings as they are written.

The docstrings of flexmodes write formulas in ASCII (``|x|``, ``mu_+``, ``(*grid, modes)``,
``cases/*.toml``), readable in ``help()`` and in an editor. reStructuredText reads some of
those characters as markup: ``|x|`` as a substitution, ``mu_`` as a hyperlink target, a lone
``*`` as the start of an emphasis. This extension escapes them before numpydoc and docutils
see the docstring, so that the site shows the text exactly as ``help()`` does and a new
formula never breaks the warnings-as-errors build. What is meant as markup is kept: inline
literals (````x````), roles (``:func:`x```), interpreted text (```x```), emphasis and strong
emphasis (``*word*``, ``**word**``), literal blocks (after a line ending in ``::``) and
doctest blocks (``>>>``).
"""

from __future__ import annotations

import re
from typing import Any

# markup that is kept as it is, in the order docutils recognises it
_KEPT = re.compile(
    r"``.+?``"  # inline literal
    r"|:[\w.+-]+(?::[\w.+-]+)*:`[^`]+`"  # role
    r"|`[^`]+`_{0,2}"  # interpreted text, or a hyperlink reference written as such
    r"|(?<![\w\\*])\*\*(?![\s*]).+?(?<![\s\\*])\*\*(?![\w*])"  # strong emphasis
    r"|(?<![\w\\*])\*(?![\s*]).+?(?<![\s\\*])\*(?![\w*])"  # emphasis
)
# a trailing underscore makes a word a hyperlink reference ("mu_+", "q_")
_TRAILING_UNDERSCORE = re.compile(r"(?<=[\w])_(?![\w])")
# what docutils accepts right after the end of an inline markup (and right before its start)
_AFTER_MARKUP = set(" \t-.,:;!?\\/'\")]}>")
_BEFORE_MARKUP = set(" \t-:/'\"<([{")


def _escape_text(text: str) -> str:
    text = text.replace("|", r"\|").replace("*", r"\*")
    return _TRAILING_UNDERSCORE.sub(r"\\_", text)


def escape_line(line: str) -> str:
    """One docstring line with its formula characters escaped and its markup kept.

    Parameters
    ----------
    line : str

    Returns
    -------
    str
        ``line`` where ``|``, ``*`` and a word's trailing ``_`` outside markup are escaped,
        and an escaped space separates a markup span from a letter that touches it (as in
        ````factor````\\ ^3).

    Examples
    --------
    >>> escape_line("error |f - f_exact| / f_exact")
    'error \\\\|f - f_exact\\\\| / f_exact'
    >>> escape_line("``|x|`` and :func:`a_b` stay")
    '``|x|`` and :func:`a_b` stay'
    """
    out: list[str] = []
    end = 0
    for match in _KEPT.finditer(line):
        out.append(_escape_text(line[end : match.start()]))
        if match.start() > 0 and line[match.start() - 1] not in _BEFORE_MARKUP:
            out.append("\\ ")
        out.append(match.group())
        end = match.end()
        if end < len(line) and line[end] not in _AFTER_MARKUP:
            out.append("\\ ")
    out.append(_escape_text(line[end:]))
    return "".join(out)


def _indent(line: str) -> int:
    return len(line) - len(line.lstrip())


def escape_docstring(lines: list[str]) -> list[str]:
    """The lines of a docstring with :func:`escape_line` applied outside literal blocks.

    A literal block is the indented text after a line ending in ``::``; a doctest block runs
    from a ``>>>`` line to the next blank line. Both are left as they are.

    Parameters
    ----------
    lines : list of str
        The docstring, one line an entry, as autodoc hands it over.

    Returns
    -------
    list of str
        As many lines.
    """
    out: list[str] = []
    literal_from: int | None = None  # indentation of the line that opened a literal block
    in_doctest = False
    for line in lines:
        blank = not line.strip()
        if literal_from is not None:
            if blank or _indent(line) > literal_from:
                out.append(line)
                continue
            literal_from = None
        if in_doctest:
            if not blank:
                out.append(line)
                continue
            in_doctest = False
        if line.lstrip().startswith(">>>"):
            in_doctest = True
            out.append(line)
            continue
        out.append(escape_line(line))
        if line.rstrip().endswith("::"):
            literal_from = _indent(line)
    return out


def _process(app: Any, what: str, name: str, obj: Any, options: Any, lines: list[str]) -> None:
    lines[:] = escape_docstring(lines)


def setup(app: Any) -> dict[str, Any]:
    app.setup_extension("sphinx.ext.autodoc")
    # before numpydoc (priority 500), which turns the sections into markup of its own
    app.connect("autodoc-process-docstring", _process, priority=400)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
