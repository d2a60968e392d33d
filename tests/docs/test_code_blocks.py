"""The code blocks of the README and of the site's pages run and print what they show.

Each fenced block is handled by its language, or by a marker in an HTML comment on the line
before it (invisible on GitHub and on the site):

- ``python``: run. A block of ``>>>`` lines is a doctest (its output compared); another
  block runs as a script. The blocks of one page share one namespace, in order.
- ``console``: each ``$ command`` runs in bash; its output (standard output and error) is
  compared with the lines under it. It must exit 0, unless those lines show an error
  (``flexmodes...: error: ...``): then it must exit non-zero.
- ``bash``: each line (``\\`` continuations joined) runs in bash and must exit 0.
- ``toml``: a case file, read by :func:`flexmodes.loads_case`.
- no language, starting with ``flexmodes SUB``: a synopsis; every option it names must be
  one that ``flexmodes SUB --help`` lists.
- ``<!-- docs-test: file NAME -->``: the block is written to NAME in the page's folder (a
  case or study file used by the blocks after it).
- ``<!-- docs-test: help REASON -->``: not run, for the REASON stated (too long for a test,
  or run elsewhere in CI). Each line must be valid bash, and each ``flexmodes`` command in it
  runs with ``--help`` appended: argparse reads the arguments in order, so the sub-command and
  the syntax of every option before ``--help`` are checked (a value that looks like an option,
  such as ``--angles -180:180:73``, fails).
- ``<!-- docs-test: syntax REASON -->``: valid bash, not run (installs, CI itself).

A block of any other kind fails the test. Outputs are compared line by line with runs of
white space equal, ``...`` matching anything within a line (a line of only ``...`` matches
any number of lines), numbers with a decimal point or an exponent equal to within one unit of
their last printed digit (or to 1e-10 relative when printed in full), integers exactly, and a run
time (``78.6 ms``, ``6.3 s``) equal to any other.

Every page runs in its own temporary folder holding a copy of ``cases/`` and of the ``.toml``
files beside the page (the case files it includes), with the running
interpreter's folder first on PATH (its ``flexmodes``; the README's ``.venv/bin/`` is that
folder).
"""

from __future__ import annotations

import contextlib
import doctest
import io
import os
import re
import shlex
import shutil
import subprocess
import sys
from dataclasses import dataclass
from decimal import Decimal
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SITE = ROOT / "docs" / "site"
BIN = Path(sys.executable).parent
#: each command of a page is a fresh process; the slowest (a study-file report) takes ~4 s of
#: CPU, so 120 s only stops a hung command on a loaded machine
COMMAND_TIMEOUT_S = 120

#: relative agreement of numbers printed in full: the exact solver refines each root to a
#: relative 1e-12 (analytic.DEFAULT_RTOL), and two requests (say 4 and 6 modes) may stop
#: at different points within it
FULL_PRECISION = 1e-10

_FENCE = re.compile(r"^(?P<indent> *)(?P<fence>`{3,}|~{3,})(?P<info>[^`]*)$")
_MARKER = re.compile(r"^\s*<!--\s*docs-test:\s*(?P<kind>\w+)\s*(?P<arg>.*?)\s*-->\s*$")
_NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")
# a run time ("(78.6 ms)", "written in 6.3 s") matches any run time
_TIMING = re.compile(r"\d+(?:\.\d+)? m?s\b")
_ERROR_LINE = re.compile(r"^flexmodes[\w ]*: error: ", re.MULTILINE)


@dataclass(frozen=True)
class Block:
    """One fenced code block of a Markdown page."""

    path: Path
    line: int  # 1-based line of the opening fence
    language: str  # the info string's first word, "" without one
    text: str
    marker: str  # the docs-test marker's kind, "" without one
    argument: str  # the rest of the marker (a file name or a reason)

    @property
    def where(self) -> str:
        return f"{self.path.relative_to(ROOT)}:{self.line}"


def blocks(path: Path) -> list[Block]:
    """The fenced code blocks of ``path`` with the marker on the line before each."""
    lines = path.read_text(encoding="utf-8").splitlines()
    found: list[Block] = []
    i = 0
    while i < len(lines):
        m = _FENCE.match(lines[i])
        if not m:
            i += 1
            continue
        fence, indent = m["fence"], len(m["indent"])
        info = m["info"].strip()
        start = i
        body: list[str] = []
        i += 1
        while i < len(lines) and lines[i].strip() != fence:
            body.append(lines[i][indent:] if lines[i][:indent].isspace() else lines[i])
            i += 1
        marker = _MARKER.match(lines[start - 1]) if start > 0 else None
        # MyST directives ({toctree}, {include}, ...) are markup, not code
        if not info.startswith("{"):
            found.append(
                Block(
                    path=path,
                    line=start + 1,
                    language=info.split()[0] if info else "",
                    text="\n".join(body) + "\n",
                    marker=marker["kind"] if marker else "",
                    argument=marker["arg"] if marker else "",
                )
            )
        i += 1
    return found


# --- comparing outputs -------------------------------------------------------------------


def _numbers_close(expected: str, actual: str) -> bool:
    """Equal to one unit of the last digit printed in ``expected``, or to ``FULL_PRECISION``.

    A value near a rounding boundary may print one unit apart on another machine; a value
    printed in full (``repr``, 16 digits) carries the solvers' round-off. An integer (a
    count, a mode number) must be exact.
    """
    if re.fullmatch(r"[-+]?\d+", expected):
        return expected.lstrip("+") == actual.lstrip("+")
    e, a = Decimal(expected), Decimal(actual)
    unit = Decimal(1).scaleb(e.as_tuple().exponent)
    return abs(a - e) <= max(unit, Decimal(FULL_PRECISION) * abs(e))


def _line_pattern(expected: str) -> tuple[re.Pattern[str], list[str]]:
    parts: list[str] = []
    numbers: list[str] = []
    pos = 0
    for m in re.finditer(_TIMING.pattern + r"|\.\.\.|" + _NUMBER.pattern + r"|\s+", expected):
        parts.append(re.escape(expected[pos : m.start()]))
        token = m.group()
        if _TIMING.fullmatch(token):
            parts.append(_TIMING.pattern)
        elif token == "...":
            parts.append(".*?")
        elif token.isspace():
            parts.append(r"\s+")
        else:
            numbers.append(token)
            parts.append(f"({_NUMBER.pattern})")
        pos = m.end()
    parts.append(re.escape(expected[pos:]))
    return re.compile("".join(parts)), numbers


def line_matches(expected: str, actual: str) -> bool:
    """Whether one output line shows what ``expected`` shows (see the module docstring)."""
    if expected.strip() == actual.strip():
        return True
    pattern, numbers = _line_pattern(expected.strip())
    m = pattern.fullmatch(actual.strip())
    return bool(m) and all(_numbers_close(e, a) for e, a in zip(numbers, m.groups(), strict=True))


def output_matches(expected: str, actual: str) -> bool:
    """Whether ``actual`` shows what ``expected`` shows, line by line."""
    exp = [s for s in expected.rstrip().splitlines()]
    act = [s for s in actual.rstrip().splitlines()]

    def match(i: int, j: int) -> bool:
        if i == len(exp):
            return j == len(act)
        if exp[i].strip() == "...":
            return any(match(i + 1, k) for k in range(j, len(act) + 1))
        return j < len(act) and line_matches(exp[i], act[j]) and match(i + 1, j + 1)

    return match(0, 0)


class _Checker(doctest.OutputChecker):
    def check_output(self, want: str, got: str, optionflags: int) -> bool:
        return super().check_output(want, got, optionflags) or output_matches(want, got)


# --- running the blocks ------------------------------------------------------------------


def _environment() -> dict[str, str]:
    env = dict(os.environ)
    env["PATH"] = f"{BIN}{os.pathsep}{env.get('PATH', '')}"
    env["PYTHONUNBUFFERED"] = "1"  # standard output and error in the order a terminal shows
    env["MPLBACKEND"] = "Agg"
    return env


def _bash(command: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        ["bash", "-c", command.replace(".venv/bin/", f"{BIN}/")],
        cwd=cwd,
        env=_environment(),
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        timeout=COMMAND_TIMEOUT_S,
        check=False,
    )


def _joined_lines(text: str) -> list[str]:
    """Lines of a shell block with ``\\`` continuations joined, blanks and comments dropped."""
    joined = re.sub(r"\\\n\s*", " ", text)
    return [s for s in joined.splitlines() if s.strip() and not s.lstrip().startswith("#")]


def _check_syntax(block: Block, cwd: Path) -> None:
    for line in _joined_lines(block.text):
        done = subprocess.run(["bash", "-n", "-c", line], capture_output=True, text=True)
        assert done.returncode == 0, f"{block.where}: not valid bash: {line}\n{done.stderr}"


def _help(args: list[str]) -> tuple[int, str]:
    """``flexmodes ARGS --help`` in this process (the same parser, without a start-up)."""
    from flexmodes.cli import main

    out = io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(out):
        try:
            status = main([*args, "--help"])
        except SystemExit as exc:  # argparse's way out, after --help or an error
            status = exc.code if isinstance(exc.code, int) else 1
    return status, out.getvalue()


def _check_help(block: Block, cwd: Path) -> None:
    _check_syntax(block, cwd)
    for line in _joined_lines(block.text):
        # the commands of a line, without its redirections
        for segment in re.split(r"&&|\|\||;|\|", line):
            words = shlex.split(segment, comments=True)
            if not words or Path(words[0]).name != "flexmodes":
                continue
            status, text = _help([w for w in words[1:] if not w.startswith((">", "<"))])
            assert status == 0, (
                f"{block.where}: `{segment.strip()}` is refused by the command line:\n{text}"
            )


def _run_bash(block: Block, cwd: Path) -> None:
    for line in _joined_lines(block.text):
        done = _bash(line, cwd)
        assert done.returncode == 0, (
            f"{block.where}: `{line}` exited {done.returncode}:\n{done.stdout}"
        )


def _run_console(block: Block, cwd: Path) -> None:
    commands: list[tuple[str, list[str]]] = []
    for line in block.text.splitlines():
        if line.startswith("$ "):
            commands.append((line[2:], []))
        elif commands:
            commands[-1][1].append(line)
        elif line.strip():
            raise AssertionError(f"{block.where}: output before the first `$ ` command")
    assert commands, f"{block.where}: a console block without a `$ ` command"
    for command, shown in commands:
        expected = "\n".join(shown)
        done = _bash(command, cwd)
        failed = done.returncode != 0
        assert failed == bool(_ERROR_LINE.search(expected)), (
            f"{block.where}: `{command}` exited {done.returncode}:\n{done.stdout}"
        )
        assert output_matches(expected, done.stdout), (
            f"{block.where}: `{command}` printed\n{done.stdout}\ninstead of\n{expected}"
        )


def _run_python(block: Block, namespace: dict) -> None:
    if block.text.lstrip().startswith(">>>"):
        test = doctest.DocTestParser().get_doctest(
            block.text, namespace, block.where, str(block.path), block.line
        )
        runner = doctest.DocTestRunner(
            checker=_Checker(), optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE
        )
        report: list[str] = []
        runner.run(test, out=report.append, clear_globs=False)
        namespace.update(test.globs)  # a DocTest runs in a copy of the namespace it is given
        assert runner.failures == 0, "".join(report)
    else:
        exec(compile(block.text, block.where, "exec"), namespace)


def _check_synopsis(block: Block, cwd: Path) -> None:
    words = block.text.split()
    assert words[0] == "flexmodes", f"{block.where}: a plain block that is not a synopsis"
    status, text = _help([words[1]])
    assert status == 0, text
    for option in sorted(set(re.findall(r"--[a-z][a-z-]*", block.text))):
        assert re.search(rf"{option}\b", text), (
            f"{block.where}: `flexmodes {words[1]} --help` has no option {option}"
        )


def run_page(path: Path, folder: Path, monkeypatch: pytest.MonkeyPatch) -> list[str]:
    """Run every block of ``path`` in ``folder``; what was done with each, for the report."""
    shutil.copytree(ROOT / "cases", folder / "cases")
    for beside in path.parent.glob("*.toml"):  # the case files a page includes
        shutil.copy(beside, folder / beside.name)
    monkeypatch.chdir(folder)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    namespace: dict = {"__name__": "__docs__"}
    done: list[str] = []
    for block in blocks(path):
        kind = block.marker or block.language or "synopsis"
        if block.marker == "file":
            assert block.argument, f"{block.where}: `docs-test: file` needs a file name"
            (folder / block.argument).write_text(block.text, encoding="utf-8")
        elif block.marker in ("help", "syntax"):
            assert block.argument, f"{block.where}: say why the block is not run"
            (_check_help if block.marker == "help" else _check_syntax)(block, folder)
        elif block.marker:
            raise AssertionError(f"{block.where}: unknown marker docs-test: {block.marker}")
        elif block.language == "python":
            _run_python(block, namespace)
        elif block.language == "console":
            _run_console(block, folder)
        elif block.language == "bash":
            _run_bash(block, folder)
        elif block.language == "toml":
            from flexmodes import loads_case

            loads_case(block.text, source=block.where)
        elif block.language == "":
            _check_synopsis(block, folder)
        else:
            raise AssertionError(
                f"{block.where}: a ```{block.language} block is neither run nor marked"
            )
        done.append(f"{block.where} {kind}")
    return done


# --- the pages ---------------------------------------------------------------------------

TUTORIALS = sorted((SITE / "tutorials").glob("*.md"))
PAGES = [SITE / "getting_started.md", *[p for p in TUTORIALS if p.name != "index.md"]]


def test_readme(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    done = run_page(ROOT / "README.md", tmp_path, monkeypatch)
    # every block of the README is handled: one python, one toml, console, bash, synopsis
    assert {d.rsplit(" ", 1)[1] for d in done} >= {"python", "toml", "console", "bash"}


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.stem)
def test_page(page: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    assert run_page(page, tmp_path, monkeypatch), f"{page} has no code block"


# --- the checker itself ------------------------------------------------------------------


@pytest.mark.parametrize(
    ("expected", "actual", "same"),
    [
        ("   1   8.381902544  bending", "   1   8.381902545  bending", True),
        ("   1   8.381902544  bending", "   1   8.381902546  bending", False),
        ("0.19 %", "0.20 %", True),
        ("0.19 %", "0.21 %", False),
        ("1e-06", "2e-06", True),
        ("1e-06", "3e-06", False),
        ("97.03563287803739", "97.03563287803733", True),
        ("97.03563287803739", "97.03563297803739", False),
        ("(... ms)", "(78.6 ms)", True),
        ("(78.6 ms)", "(606.8 ms)", True),
        ("written in 6.3 s: 1 of 1", "written in 12 s: 1 of 1", True),
        ("written in 6.3 s: 1 of 1", "written in 12 s: 2 of 1", False),
        ("mode 1", "mode 1 extra", False),
        ("mode 1", "mode 2", False),
        ("bending", "axial", False),
    ],
)
def test_line_matching(expected: str, actual: str, same: bool) -> None:
    assert line_matches(expected, actual) is same


def test_ellipsis_lines() -> None:
    assert output_matches("a\n...\nz", "a\nb\nc\nz")
    assert output_matches("a\n...\nz", "a\nz")
    assert not output_matches("a\n...\nz", "a\nb")
    assert not output_matches("a\nb", "a\nb\nc")


def test_help_check_catches_an_option_value_read_as_an_option(tmp_path: Path) -> None:
    # the README once showed `--angles -180:180:73,...`, which argparse reads as an option
    block = Block(
        path=ROOT / "README.md",
        line=1,
        language="bash",
        text="flexmodes sweep cases/x.toml --angles -180:180:73,-180:180:73\n",
        marker="help",
        argument="a test",
    )
    with pytest.raises(AssertionError, match="refused by the command line"):
        _check_help(block, tmp_path)
    _check_help(
        Block(**{**block.__dict__, "text": block.text.replace("--angles ", "--angles=")}),
        tmp_path,
    )
