"""Mode shapes drawn to scale: the exact modes of an arm in each posture, in metres, with the
deformation scale stated, joints, joint bodies and payload marked, elastic joints drawn
differently from rigid ones, the undeformed arm beneath; optionally each mode's MAC partner
in a second theory drawn over it (the paper's Figure 5).
"""

from __future__ import annotations

import functools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

from flexmodes.model import THEORIES, Manipulator, Theory
from flexmodes.results import ModalResult
from validation import plotting
from validation.checks import Check
from validation.runner import Failure, Outcome, Runner, SolveTask, serial_runner
from validation.studies import FigurePlan, ParseContext, SectionPlan, Study
from validation.studies.base import StudyReader, Variant, failures, make_variant, posture_key

KEY = "shapes"
TITLE = "Mode shapes"


@dataclass(frozen=True)
class ShapesSpec:
    """What to draw.

    Attributes
    ----------
    base : Manipulator
    postures : tuple of tuple of float
    theory : str
    compare : str
        A second theory whose MAC partners are drawn dashed ('' for none).
    modes : int
    """

    base: Manipulator
    postures: tuple[tuple[float, ...], ...]
    theory: Theory = "timoshenko"
    compare: Theory | Literal[""] = ""
    modes: int = 10

    def variants(self) -> list[Variant]:
        """One per posture."""
        return [make_variant(self.base, 1.0, p) for p in self.postures]


@dataclass(frozen=True)
class ShapesData:
    """The exact results to draw.

    Attributes
    ----------
    spec : ShapesSpec
    results : dict
        (i_posture, theory) -> outcome.
    failures : tuple of Failure
    """

    spec: ShapesSpec
    results: dict[tuple[int, str], Outcome]
    failures: tuple[Failure, ...]


def exact_shapes(spec: ShapesSpec, *, run: Runner | None = None) -> ShapesData:
    """The exact modes of every posture (and the second theory's)."""
    run = run or serial_runner()
    theories = [spec.theory] + ([spec.compare] if spec.compare else [])
    keys = [(ip, th) for ip in range(len(spec.postures)) for th in theories]
    variants = spec.variants()
    outcomes = run(
        [SolveTask(variants[ip].manipulator, "analytic", th, spec.modes) for ip, th in keys]
    )
    return ShapesData(spec, dict(zip(keys, outcomes, strict=True)), failures(outcomes))


def parse(r: StudyReader, t: Mapping[str, Any], ctx: ParseContext) -> ShapesSpec:
    """The ``[shapes]`` table of a study file."""
    base = r.case(t, KEY)
    theory = r.choice(t, "theory", KEY, THEORIES, "timoshenko")
    options: tuple[Theory | Literal[""], ...] = ("", *THEORIES)
    compare = r.choice(t, "compare", KEY, options, "")
    if compare == theory:
        raise r.fail(f"{KEY}.compare", repr(compare), "a theory other than theory, or ''")
    return ShapesSpec(
        base=base,
        postures=r.postures(t, KEY, base, default=[base.angles_deg[1:]]),
        theory=theory,
        compare=compare,
        modes=r.integer(t, "modes", KEY, ctx.modes, 1),
    )


def section(data: ShapesData, checks_: Sequence[Check]) -> SectionPlan:
    """One figure per posture."""
    s = data.spec
    figures = []
    for ip, v in enumerate(s.variants()):
        main = data.results[ip, s.theory]
        other = data.results.get((ip, s.compare)) if s.compare else None
        if not isinstance(main, ModalResult):
            continue
        amp = plotting.shape_amplitude(main)
        compare = other if isinstance(other, ModalResult) else None
        figures.append(
            FigurePlan(
                f"shapes_{posture_key(v.angles_deg)}",
                f"Mode shapes at {v.posture_text} deg",
                f"The first {s.modes} exact modes ({s.theory}) in the global frame, axes in "
                f"metres; each mode is normalised to a largest displacement of 1 and drawn "
                f"at {amp:.3g} m ({100 * plotting.SHAPE_SCALE:g} % of the arm's extent) over "
                "the undeformed arm (grey)"
                + (f"; dashed: its MAC partner in {s.compare}" if compare else "")
                + ". Triangle: the ground at the shoulder; filled dots: rigid joints; large "
                "open dots: elastic joints (springs), small open dots: pins; squares: joint "
                "bodies (motors); diamond: the payload.",
                functools.partial(
                    plotting.plot_mode_shapes, v.manipulator, main, modes=s.modes, compare=compare
                ),
            )
        )
    return SectionPlan(
        text=f"The exact mode shapes of {s.base.name}, drawn to scale.",
        tables=(),
        figures=tuple(figures),
    )


STUDY = Study(
    key=KEY,
    title=TITLE,
    part="results",
    order=40,
    keys=("case", "postures", "theory", "compare", "modes"),
    parse=parse,
    run=lambda spec, run=None: exact_shapes(spec, run=run),
    planned=lambda spec: len(spec.postures) * (2 if spec.compare else 1),
    checks=lambda data: [],
    section=section,
)
