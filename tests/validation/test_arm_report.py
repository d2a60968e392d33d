"""``flexmodes report CASE.toml`` on an arm the repository does not ship (written here): every
section is there, fem and exudyn are each compared with the exact solver under a stated
tolerance, the page opens in headless Chromium with no console error and every image
decoded, and the arm's name, hostile on purpose, is data everywhere (HTML, Markdown, figures,
terminal).

The report runs once (the ``--quick`` profile, both cores) and the tests read it.
"""

from __future__ import annotations

import html.parser
import json
import re
from pathlib import Path

import pytest

from flexmodes.cli import main
from validation.checks import EXUDYN_REL_TOL, FEM_REL_TOL
from validation.screenshots import capture

#: A name that would be markup in HTML and Markdown, a heading after a newline, a table cell
#: break, an ANSI escape on a terminal, and mathtext in matplotlib.
HOSTILE = (
    "<script>alert(1)</script> <img src=x onerror='alert(2)'> | cell\\n## heading "
    "\\u001b[31mred $\\\\foo{x}$ *bold* [link](http://example.invalid)"
)

#: A three-link aluminium tube arm with an elastic shoulder, joint motors and a payload.
ARM = f'''
name = "{HOSTILE}"
description = "Tube arm of the report test; an elastic shoulder."

[material]
youngs_modulus = 70.0e9
poisson_ratio = 0.33
density = 2700.0

[[links]]
length = 0.8
section = {{ shape = "tube", diameter = 0.06, wall = 0.003 }}
tip_mass = 3.0
tip_inertia = 0.01

[[links]]
length = 0.6
section = {{ shape = "tube", diameter = 0.05, wall = 0.0025 }}
tip_mass = 2.0
tip_inertia = 0.005

[[links]]
length = 0.4
section = {{ shape = "tube", diameter = 0.04, wall = 0.002 }}
tip_mass = 1.5
tip_inertia = 0.002

[[joints]]
angle_deg = 0.0
stiffness = 5.0e4

[[joints]]
angle_deg = 30.0

[[joints]]
angle_deg = -45.0
'''


class _Tags(html.parser.HTMLParser):
    """The elements, attribute names and image sources of a page."""

    def __init__(self) -> None:
        super().__init__()
        self.names: set[str] = set()
        self.attributes: set[str] = set()
        self.sources: list[str] = []

    def handle_starttag(self, tag, attrs):
        self.names.add(tag)
        self.attributes.update(name for name, _ in attrs)
        if tag == "img":
            self.sources.extend(v or "" for n, v in attrs if n == "src")


SECTIONS = (
    "model",
    "arm",
    "shapes",
    "frequency_response",
    "joint_flexibility",
    "posture_map",
    "convergence",
)


@pytest.fixture(scope="module")
def arm_report(tmp_path_factory):
    """(exit status, stderr, report folder) of one quick single-arm report."""
    folder = tmp_path_factory.mktemp("arm")
    case = folder / "tube_arm.toml"
    case.write_text(ARM)
    out = folder / "report"
    import contextlib
    import io

    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        code = main(
            [
                "report",
                str(case),
                "--quick",
                "--out",
                str(out),
                "--jobs",
                "2",
                "--no-progress",
            ]
        )
    return code, err.getvalue(), out


@pytest.mark.slow
def test_every_section_is_there_in_order(arm_report):
    code, err, out = arm_report
    assert code == 0, err
    html = (out / "index.html").read_text()
    positions = [html.index(f'id="{key}-study"') for key in SECTIONS]
    assert positions == sorted(positions)  # inputs, results, then validation detail
    assert positions[-1] < html.index('id="summary"') < html.index('id="provenance"')
    for text in (
        "Model summary",
        "Natural frequencies",
        "Theories compared",
        "Mode shapes",
        "Frequency responses",
        "Joint flexibility",
        "Posture map",
        "Convergence",
        "Cross-checks",
        "Provenance",
        "Timoshenko cut-off",
        "as good as rigid",
    ):
        assert text in html, text


@pytest.mark.slow
def test_fem_and_exudyn_are_compared_with_the_exact_solver_under_a_stated_tolerance(arm_report):
    _, _, out = arm_report
    checks = json.loads((out / "data" / "report.json").read_text())["checks"]
    by_name = {c["name"]: c for c in checks}
    fem = by_name["fem frequencies match the exact ones (timoshenko)"]
    exu = by_name["exudyn frequencies match the exact ones (timoshenko)"]
    assert fem["tolerance"] == FEM_REL_TOL and exu["tolerance"] == EXUDYN_REL_TOL
    assert fem["passed"] and exu["passed"] and fem["compared"] == exu["compared"] == 6
    for c in checks:
        # every tolerance has its reason, which cites no issue and no file outside the repo
        assert c["reason"] and not re.search(r"issue|shared/", c["reason"], re.I), c["name"]
        assert c["passed"], (c["name"], c["value"], c["worst_case"])
    # the natural-frequency table shows both solvers with MAC beside the exact values
    table = json.loads((out / "data" / "arm_frequencies_30_m45.json").read_text())
    assert {"f exact Hz", "fem rel. diff", "fem MAC", "exudyn rel. diff", "exudyn MAC"} <= set(
        table["columns"]
    )


@pytest.mark.slow
def test_the_convergence_and_sweep_tables_say_what_was_asked(arm_report):
    _, _, out = arm_report
    orders = json.loads((out / "data" / "convergence_orders.json").read_text())
    assert "elements/link for 1e-06 (all modes)" in orders["columns"]
    assert "elements/link for 1e-09 (all modes)" in orders["columns"]
    rigid = json.loads((out / "data" / "joint_flexibility_rigid.json").read_text())
    assert [row[0] for row in rigid["rows"]] == [1, 2, 3]  # every joint swept on its own
    grid = json.loads((out / "data" / "posture_map_all.json").read_text())
    assert len(grid["rows"]) == 13 * 13


@pytest.mark.slow
def test_a_hostile_name_is_data_in_html_and_markdown(arm_report):
    _, err, out = arm_report
    html = (out / "index.html").read_text()
    md = (out / "report.md").read_text()
    # HTML: no element or attribute of the name, only its escaped text
    tags = _Tags()
    tags.feed(html)
    assert "script" not in tags.names
    assert not [a for a in tags.attributes if a.startswith("on")]
    assert {src[:5] for src in tags.sources} == {"data:"}  # only our own embedded figures
    assert "&lt;script&gt;" in html
    # Markdown: no tag, no heading, no table break, no link made of the name
    assert "<script" not in md and "<img" not in md
    assert not re.search(r"^#+ heading", md, re.M)
    assert "](http://example.invalid)" not in md
    assert "&lt;script&gt;" in md and r"\|" in md
    # every line of a table has the table's number of cells (the name's "|" is escaped)
    for block in re.findall(r"(?:^\|.*\|\n)+", md, re.M):
        rows = block.strip().split("\n")
        counts = {len(re.findall(r"(?<!\\)\|", r)) for r in rows}
        assert len(counts) == 1, rows[:3]
    # the terminal lines have no escape character
    assert "\x1b" not in err and "open " in err.strip().splitlines()[-1]
    assert err.strip().splitlines()[-1].endswith("index.html")


@pytest.mark.slow
@pytest.mark.browser
def test_the_arm_report_opens_in_headless_chromium(arm_report, tmp_path):
    _, _, out = arm_report
    check = capture(out, tmp_path, name="arm")
    assert check.problems == () and check.undecoded == ()
    assert check.images == len(list((out / "figures").glob("*.png"))) > 5
    assert {p.name for p in check.shots} == {"arm-first-screen.png", "arm-mode-shapes.png"}
    assert all(Path(p).stat().st_size > 10_000 for p in check.shots)
