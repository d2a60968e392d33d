"""The one TOML reader of case files and study files: bounded, and refusing in one line.

Only a regular file is read (a FIFO would block, a device such as ``/dev/zero`` never ends),
at most :data:`MAX_BYTES` of it, as UTF-8 without a byte-order mark, nested at most
:data:`MAX_DEPTH` tables or arrays deep. Every refusal is a :class:`~flexmodes.errors.CaseError`
naming the file, what was found and what is allowed.
"""

from __future__ import annotations

import os
import stat
import sys
import tomllib
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from flexmodes.errors import CaseError

#: Largest file read, bytes. The largest bundled file is a few kB; a case of 1000 links is
#: about 150 kB.
MAX_BYTES = 4 * 1024 * 1024

#: Deepest nesting of tables and arrays accepted. Case files nest 3 deep
#: (``links[1].section.shape``), study files 4.
MAX_DEPTH = 16


def _depth(value: Any, *, limit: int) -> int:
    """Nesting depth of tables and arrays in ``value``, counted up to ``limit`` + 1.

    Without recursion: dotted keys (``a.b.c...``) and table headers nest as deep as the file
    is long without troubling the TOML parser, and a recursive walk would overflow the
    stack on them.
    """
    deepest = 0
    stack: list[tuple[Any, int]] = [(value, 0)]
    while stack:
        node, depth = stack.pop()
        if isinstance(node, Mapping):
            children: Iterable[Any] = node.values()
        elif isinstance(node, list):
            children = node
        else:
            continue
        depth += 1
        deepest = max(deepest, depth)
        if deepest > limit:
            break
        stack.extend((child, depth) for child in children)
    return deepest


def parse_toml(text: str, *, source: str, kind: str) -> dict[str, Any]:
    """Parse TOML text, refusing invalid or over-nested documents.

    Parameters
    ----------
    text : str
        The document.
    source : str
        The file name used in messages.
    kind : str
        What the document is, for messages (``"case file"``, ``"study file"``).

    Returns
    -------
    dict
        The parsed document.

    Raises
    ------
    CaseError
        For invalid TOML or nesting deeper than :data:`MAX_DEPTH`.
    """
    if text.startswith("\ufeff"):
        raise CaseError(
            source,
            "",
            "a byte-order mark (U+FEFF, bytes EF BB BF in UTF-8) at the start",
            f"a UTF-8 {kind} without a byte-order mark (save it as plain UTF-8)",
        )
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise CaseError(source, "", f"invalid TOML ({exc})", f"a valid TOML {kind}") from None
    except RecursionError:
        raise CaseError(
            source,
            "",
            "arrays or tables nested too deeply to parse",
            f"a {kind} nested at most {MAX_DEPTH} levels deep",
        ) from None
    except ValueError as exc:
        # valid TOML, but an integer of more digits than Python converts
        digits = sys.get_int_max_str_digits()
        found = (
            f"an integer of more than {digits} digits"
            if "digits" in str(exc)
            else f"a value that cannot be read ({exc})"
        )
        raise CaseError(source, "", found, f"a valid TOML {kind} of ordinary numbers") from None
    depth = _depth(doc, limit=MAX_DEPTH)
    if depth > MAX_DEPTH:
        raise CaseError(
            source,
            "",
            f"arrays or tables nested more than {MAX_DEPTH} levels deep",
            f"a {kind} nested at most {MAX_DEPTH} levels deep",
        )
    return doc


def read_toml(path: str | Path, *, kind: str) -> dict[str, Any]:
    """Read and parse a TOML file, refusing anything but a small regular UTF-8 file.

    Parameters
    ----------
    path : str or Path
        The file (a symbolic link is followed, and what it points to is checked).
    kind : str
        What the file is, for messages (``"case file"``, ``"study file"``).

    Returns
    -------
    dict
        The parsed document.

    Raises
    ------
    CaseError
        For a missing, special, oversized, unreadable, non-UTF-8 or invalid file.
    """
    p = Path(path)
    source = str(p)
    try:
        info = os.stat(p)
    except ValueError:
        # a NUL byte in the path (possible from Python, not from a shell)
        raise CaseError(
            repr(source), "", "a path with a NUL byte", f"the path of a readable TOML {kind}"
        ) from None
    except FileNotFoundError:
        raise CaseError(source, "", "no such file", f"the path of a readable TOML {kind}") from None
    except OSError as exc:
        raise CaseError(
            source, "", f"a path that cannot be read ({exc.strerror})", f"a readable TOML {kind}"
        ) from None
    if not stat.S_ISREG(info.st_mode):
        special = "a special file (not a regular file)"
        what = "a directory" if stat.S_ISDIR(info.st_mode) else special
        raise CaseError(source, "", what, f"a regular TOML {kind}")
    if info.st_size > MAX_BYTES:
        raise CaseError(
            source,
            "",
            f"a file of {info.st_size} bytes",
            f"a {kind} of at most {MAX_BYTES} bytes",
        )
    try:
        # O_NONBLOCK: should the file have been swapped for a FIFO since the stat, the open
        # does not wait for a writer.
        fd = os.open(p, os.O_RDONLY | os.O_NONBLOCK)
        with os.fdopen(fd, "rb") as f:
            if not stat.S_ISREG(os.fstat(f.fileno()).st_mode):
                raise CaseError(source, "", "a special file (not a regular file)", f"a {kind}")
            raw = f.read(MAX_BYTES + 1)
    except OSError as exc:
        raise CaseError(
            source, "", f"an unreadable file ({exc.strerror})", f"a readable TOML {kind}"
        ) from None
    if len(raw) > MAX_BYTES:
        raise CaseError(
            source,
            "",
            f"a file of more than {MAX_BYTES} bytes",
            f"a {kind} of at most {MAX_BYTES} bytes",
        )
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw[: exc.start].count(b"\n") + 1
        raise CaseError(
            source,
            "",
            f"a byte that is not UTF-8 (0x{raw[exc.start]:02X} at line {line})",
            f"a UTF-8 encoded TOML {kind}",
        ) from None
    return parse_toml(text, source=source, kind=kind)
