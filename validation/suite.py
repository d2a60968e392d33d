"""Study files (TOML) in, a suite of study specifications out; running a suite.

A study file declares which studies a report runs and on what: the case files, thickening
factors, postures, meshes and stiffness grids. The bundled ones live in
``validation/studies/`` (``default`` is everything of issue 6, ``quick`` a reduced grid for
the tests and CI); ``--suite`` takes such a name or the path of any study file.

Case paths in a study file are taken relative to the study file's folder first, then to the
project's ``cases/`` folder.

The format (every table optional; a study whose table is absent is not run)::

    name = "default"
    description = "free text"
    modes = 10                                   # default for every study

    [theories]                                   # the paper's Tables 2-6
    case = "two_link_paper.toml"
    thickenings = [1, 10, 25, 50, 100]
    postures = [[0], [45], [90]]                 # theta_2 ... theta_n, degrees
    theories = ["timoshenko", "euler-bernoulli", "inextensible"]

    [three_link]
    case = "three_link_industrial.toml"
    postures = [[45, 45], [45, 90], [90, -90], [90, 90]]
    theories = ["timoshenko", "euler-bernoulli"]
    solvers = ["analytic", "fem", "exudyn"]

    [solvers]                                    # exact against each candidate
    studies = ["theories", "three_link"]         # on every variant of these studies
    [[solvers.candidates]]
    solver = "fem"
    theories = ["timoshenko", "euler-bernoulli", "inextensible"]
    note = "why a theory is left out, if one is"

    [convergence]
    case = "two_link_paper.toml"
    variants = [{ thickening = 10, posture = [45] }]
    solvers = ["fem", "exudyn"]
    theories = ["timoshenko", "euler-bernoulli"]
    elements = [2, 4, 8, 16, 32, 64, 128, 256]

    [joint_stiffness]                            # the paper's Table 7
    case = "two_link_paper.toml"
    thickenings = [1, 10, 25, 50, 100]
    postures = [[0], [45], [90]]
    k_min = 1e2
    k_max = 1e11
    points_per_decade = 4
    fem_points_per_decade = 1
    refine_iterations = 4
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from flexmodes.cases import load_case
from flexmodes.errors import CaseError
from flexmodes.model import THEORIES, Manipulator
from flexmodes.results import SOLVERS
from flexmodes.tomlfile import read_toml
from validation.runner import Failure, Runner, serial_runner
from validation.study import (
    Candidate,
    ConvergenceData,
    ConvergenceSpec,
    SolversData,
    SolversSpec,
    SweepData,
    SweepSpec,
    TheoriesData,
    TheoriesSpec,
    ThreeLinkData,
    ThreeLinkSpec,
    Variant,
    convergence,
    joint_stiffness_sweep,
    make_variant,
    solvers_compared,
    theories_compared,
    three_link,
)

#: The folder of the bundled study files.
STUDIES_DIR = Path(__file__).resolve().parent / "studies"
#: The project's case files (present in a checkout; a study file may also use its own folder).
CASES_DIR = Path(__file__).resolve().parent.parent / "cases"

#: The order studies run in (the solver comparison reuses the solves of the two before it).
STUDY_ORDER: tuple[str, ...] = (
    "theories",
    "three_link",
    "solvers",
    "convergence",
    "joint_stiffness",
)
STUDY_TITLES: Mapping[str, str] = {
    "theories": "Theories compared (the paper's Tables 2-6)",
    "three_link": "Three-link industrial arm",
    "solvers": "Solvers compared",
    "convergence": "Convergence",
    "joint_stiffness": "Joint-stiffness sweep (the paper's Table 7)",
}

_TOP_KEYS = ("name", "description", "modes", *STUDY_ORDER)
_KEYS: Mapping[str, tuple[str, ...]] = {
    "theories": ("case", "thickenings", "postures", "theories", "modes"),
    "three_link": ("case", "postures", "theories", "solvers", "modes"),
    "solvers": ("studies", "candidates", "modes"),
    "candidate": ("solver", "theories", "method", "elements", "note"),
    "convergence": (
        "case",
        "variants",
        "solvers",
        "theories",
        "elements",
        "modes",
        "targets",
        "fit_floor",
        "fit_ceiling",
    ),
    "variant": ("thickening", "posture"),
    "joint_stiffness": (
        "case",
        "thickenings",
        "postures",
        "k_min",
        "k_max",
        "points_per_decade",
        "fem_points_per_decade",
        "joints",
        "theory",
        "modes",
        "drop",
        "refine_iterations",
    ),
}


@dataclass(frozen=True)
class Suite:
    """The studies of one report.

    Attributes
    ----------
    name, description : str
    source : str
        The study file it was read from.
    theories, three_link, solvers, convergence, joint_stiffness : spec or None
        ``None`` for a study the file does not declare.
    """

    name: str
    description: str
    source: str
    theories: TheoriesSpec | None = None
    three_link: ThreeLinkSpec | None = None
    solvers: SolversSpec | None = None
    convergence: ConvergenceSpec | None = None
    joint_stiffness: SweepSpec | None = None

    def studies(self) -> list[str]:
        """Names of the declared studies, in :data:`STUDY_ORDER`."""
        return [s for s in STUDY_ORDER if getattr(self, s) is not None]


@dataclass(frozen=True)
class SuiteData:
    """The data of every study of a suite, with run times.

    Attributes
    ----------
    suite : Suite
    theories, three_link, solvers, convergence, joint_stiffness : data or None
    run_time_s : Mapping
        study -> wall time, s.
    started : str
        ISO 8601 time the run started (UTC).
    """

    suite: Suite
    theories: TheoriesData | None
    three_link: ThreeLinkData | None
    solvers: SolversData | None
    convergence: ConvergenceData | None
    joint_stiffness: SweepData | None
    run_time_s: Mapping[str, float]
    started: str

    def failures(self) -> list[Failure]:
        """Every failed solve of every study, each once."""
        out: dict[Failure, None] = {}
        for name in self.suite.studies():
            data = getattr(self, name)
            out.update(dict.fromkeys(data.failures))
        return list(out)


# --------------------------------------------------------------------------------------------
# Reading study files
# --------------------------------------------------------------------------------------------


class _Reader:
    def __init__(self, source: str, folder: Path) -> None:
        self.source = source
        self.folder = folder
        self._cases: dict[Path, Manipulator] = {}

    def fail(self, key: str, found: str, allowed: str) -> CaseError:
        return CaseError(self.source, key, found, allowed)

    def table(self, doc: Mapping[str, Any], name: str, key: str, keys: tuple[str, ...]) -> Any:
        t = doc[name]
        path = f"{key}.{name}" if key else name
        if not isinstance(t, Mapping):
            raise self.fail(path, repr(t), "a table")
        for k in t:
            if k not in keys:
                raise self.fail(f"{path}.{k}", "an unknown key", "one of " + ", ".join(keys))
        return t

    def case(self, t: Mapping[str, Any], key: str) -> Manipulator:
        if "case" not in t:
            raise self.fail(f"{key}.case", "nothing (the key is missing)", "a case file name")
        name = t["case"]
        if not isinstance(name, str):
            raise self.fail(f"{key}.case", repr(name), "a case file name (a string)")
        for folder in (self.folder, CASES_DIR):
            path = (folder / name).resolve()
            if path.is_file():
                if path not in self._cases:
                    self._cases[path] = load_case(path)
                return self._cases[path]
        raise self.fail(
            f"{key}.case",
            repr(name),
            f"a case file in {self.folder} or {CASES_DIR}",
        )

    def number(self, t: Mapping[str, Any], name: str, key: str, default: Any, low: float) -> Any:
        v = t.get(name, default)
        if (
            isinstance(v, bool)
            or not isinstance(v, int | float)
            or not math.isfinite(v)
            or v <= low
        ):
            raise self.fail(f"{key}.{name}", repr(v), f"a finite number > {low:g}")
        return v

    def integer(self, t: Mapping[str, Any], name: str, key: str, default: int, low: int) -> int:
        v = t.get(name, default)
        if isinstance(v, bool) or not isinstance(v, int) or v < low:
            raise self.fail(f"{key}.{name}", repr(v), f"an integer >= {low}")
        return v

    def numbers(self, t: Mapping[str, Any], name: str, key: str, default: Any = None) -> tuple:
        v = t.get(name, default)
        if v is None:
            raise self.fail(f"{key}.{name}", "nothing (the key is missing)", "a list of numbers")
        ok = (
            isinstance(v, list)
            and v
            and all(
                isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)
                for x in v
            )
        )
        if not ok:
            raise self.fail(f"{key}.{name}", repr(v), "a non-empty list of finite numbers")
        return tuple(v)

    def postures(
        self, t: Mapping[str, Any], key: str, base: Manipulator, name: str = "postures"
    ) -> tuple[tuple[float, ...], ...]:
        v = t.get(name)
        want = base.n_links - 1
        allowed = f"a list of lists of {want} angles in degrees (theta_2 ... theta_{base.n_links})"
        if not isinstance(v, list) or not v:
            raise self.fail(f"{key}.{name}", repr(v), allowed)
        out = []
        for i, p in enumerate(v):
            if not (
                isinstance(p, list)
                and len(p) == want
                and all(isinstance(x, int | float) and not isinstance(x, bool) for x in p)
            ):
                raise self.fail(f"{key}.{name}[{i}]", repr(p), allowed)
            out.append(tuple(float(x) for x in p))
        return tuple(out)

    def choices(
        self,
        t: Mapping[str, Any],
        name: str,
        key: str,
        allowed: tuple[str, ...],
        default: tuple[str, ...],
    ) -> tuple[str, ...]:
        v = t.get(name, list(default))
        if not isinstance(v, list) or not v or not all(x in allowed for x in v):
            raise self.fail(f"{key}.{name}", repr(v), "a non-empty list of: " + ", ".join(allowed))
        return tuple(v)


def load_suite(name_or_path: str | Path) -> Suite:
    """Read a study file: a bundled suite name (``default``, ``quick``) or a path.

    Raises
    ------
    flexmodes.errors.CaseError
        For a missing or invalid study file, naming the file and key.
    """
    text = str(name_or_path)
    path = Path(text)
    if not (text.endswith(".toml") or path.is_file()):
        path = STUDIES_DIR / f"{text}.toml"
    if not path.is_file():
        bundled = sorted(p.stem for p in STUDIES_DIR.glob("*.toml"))
        raise CaseError(
            str(name_or_path),
            "",
            "no such study file",
            f"a bundled suite ({', '.join(bundled)}) or the path of a study file",
        )
    doc = read_toml(path, kind="study file")
    return parse_suite(doc, source=str(path), folder=path.parent)


def parse_suite(doc: Mapping[str, Any], *, source: str, folder: Path) -> Suite:
    """Build a :class:`Suite` from a parsed study file (see the module docstring)."""
    r = _Reader(source, folder)
    for k in doc:
        if k not in _TOP_KEYS:
            raise r.fail(k, "an unknown key", "one of " + ", ".join(_TOP_KEYS))
    name = doc.get("name", Path(source).stem)
    if not isinstance(name, str):
        raise r.fail("name", repr(name), "a string")
    description = doc.get("description", "")
    if not isinstance(description, str):
        raise r.fail("description", repr(description), "a string")
    modes = r.integer(doc, "modes", "", 10, 1)
    specs: dict[str, Any] = {}

    if "theories" in doc:
        t = r.table(doc, "theories", "", _KEYS["theories"])
        base = r.case(t, "theories")
        specs["theories"] = TheoriesSpec(
            base=base,
            thickenings=tuple(float(x) for x in r.numbers(t, "thickenings", "theories", [1])),
            postures=r.postures(t, "theories", base),
            theories=r.choices(t, "theories", "theories", THEORIES, THEORIES),
            modes=r.integer(t, "modes", "theories", modes, 1),
        )
    if "three_link" in doc:
        t = r.table(doc, "three_link", "", _KEYS["three_link"])
        base = r.case(t, "three_link")
        solvers = r.choices(t, "solvers", "three_link", SOLVERS, SOLVERS)
        if solvers[0] != "analytic":
            raise r.fail(
                "three_link.solvers", repr(list(solvers)), "a list starting with 'analytic'"
            )
        specs["three_link"] = ThreeLinkSpec(
            base=base,
            postures=r.postures(t, "three_link", base),
            theories=r.choices(
                t, "theories", "three_link", THEORIES, ("timoshenko", "euler-bernoulli")
            ),
            solvers=solvers,
            modes=r.integer(t, "modes", "three_link", modes, 1),
        )
    if "solvers" in doc:
        t = r.table(doc, "solvers", "", _KEYS["solvers"])
        from_studies = r.choices(t, "studies", "solvers", ("theories", "three_link"), ())
        variants: list[Variant] = []
        for s in from_studies:
            if s not in specs:
                raise r.fail("solvers.studies", repr(s), "a study declared in the same file")
            variants.extend(specs[s].variants())
        cands = t.get("candidates")
        if not isinstance(cands, list) or not cands:
            raise r.fail("solvers.candidates", repr(cands), "an array of [[solvers.candidates]]")
        candidates = []
        for i, c in enumerate(cands):
            key = f"solvers.candidates[{i}]"
            if not isinstance(c, Mapping):
                raise r.fail(key, repr(c), "a table")
            for k in c:
                if k not in _KEYS["candidate"]:
                    raise r.fail(
                        f"{key}.{k}", "an unknown key", "one of " + ", ".join(_KEYS["candidate"])
                    )
            solver = c.get("solver")
            if solver not in SOLVERS:
                raise r.fail(f"{key}.solver", repr(solver), "one of " + ", ".join(SOLVERS))
            method = c.get("method")
            if method is not None and (solver != "analytic" or not isinstance(method, str)):
                raise r.fail(f"{key}.method", repr(method), "a method name, for analytic only")
            if solver == "analytic" and method is None:
                raise r.fail(
                    f"{key}.method", "nothing", "a method (analytic is compared with itself)"
                )
            elements = c.get("elements")
            if elements is not None:
                elements = r.integer(c, "elements", key, 1, 1)
            candidates.append(
                Candidate(
                    solver=solver,
                    theories=r.choices(c, "theories", key, THEORIES, THEORIES),
                    method=method,
                    elements=elements,
                    note=str(c.get("note", "")),
                )
            )
        specs["solvers"] = SolversSpec(
            variants=tuple(variants),
            candidates=tuple(candidates),
            modes=r.integer(t, "modes", "solvers", modes, 1),
        )
    if "convergence" in doc:
        t = r.table(doc, "convergence", "", _KEYS["convergence"])
        base = r.case(t, "convergence")
        raw = t.get("variants")
        if not isinstance(raw, list) or not raw:
            raise r.fail("convergence.variants", repr(raw), "a list of {thickening, posture}")
        conv_variants = []
        for i, v in enumerate(raw):
            key = f"convergence.variants[{i}]"
            if not isinstance(v, Mapping) or any(k not in _KEYS["variant"] for k in v):
                raise r.fail(key, repr(v), "a table with keys thickening, posture")
            thickening = r.number(v, "thickening", key, 1.0, 0.0)
            (posture,) = r.postures({"posture": [v.get("posture")]}, key, base, name="posture")
            conv_variants.append(make_variant(base, float(thickening), posture))
        elements = r.numbers(t, "elements", "convergence")
        if not all(isinstance(n, int) and n >= 1 for n in elements) or list(elements) != sorted(
            set(elements)
        ):
            raise r.fail(
                "convergence.elements", repr(list(elements)), "ascending distinct integers >= 1"
            )
        specs["convergence"] = ConvergenceSpec(
            variants=tuple(conv_variants),
            solvers=r.choices(t, "solvers", "convergence", ("fem", "exudyn"), ("fem", "exudyn")),
            theories=r.choices(
                t, "theories", "convergence", THEORIES, ("timoshenko", "euler-bernoulli")
            ),
            elements=tuple(int(n) for n in elements),
            modes=r.integer(t, "modes", "convergence", modes, 1),
            targets=tuple(float(x) for x in r.numbers(t, "targets", "convergence", [1e-3, 1e-6])),
            fit_floor=float(r.number(t, "fit_floor", "convergence", 1e-10, 0.0)),
            fit_ceiling=float(r.number(t, "fit_ceiling", "convergence", 1e-2, 0.0)),
        )
    if "joint_stiffness" in doc:
        t = r.table(doc, "joint_stiffness", "", _KEYS["joint_stiffness"])
        key = "joint_stiffness"
        base = r.case(t, key)
        k_min = float(r.number(t, "k_min", key, 1e2, 0.0))
        k_max = float(r.number(t, "k_max", key, 1e11, k_min))
        joints = r.numbers(t, "joints", key, [1, 2])
        if not all(isinstance(j, int) and 1 <= j <= base.n_links for j in joints):
            raise r.fail(f"{key}.joints", repr(list(joints)), f"joint numbers in 1..{base.n_links}")
        theory = t.get("theory", "timoshenko")
        if theory not in THEORIES:
            raise r.fail(f"{key}.theory", repr(theory), "one of " + ", ".join(THEORIES))
        drop = float(r.number(t, "drop", key, 0.01, 0.0))
        if drop >= 1:
            raise r.fail(f"{key}.drop", repr(drop), "a fraction in (0, 1)")
        specs["joint_stiffness"] = SweepSpec(
            base=base,
            thickenings=tuple(float(x) for x in r.numbers(t, "thickenings", key, [1])),
            postures=r.postures(t, key, base),
            k_min=k_min,
            k_max=k_max,
            points_per_decade=r.integer(t, "points_per_decade", key, 4, 1),
            fem_points_per_decade=r.integer(t, "fem_points_per_decade", key, 1, 1),
            joints=tuple(int(j) for j in joints),
            theory=theory,
            modes=r.integer(t, "modes", key, modes, 1),
            drop=drop,
            refine_iterations=r.integer(t, "refine_iterations", key, 4, 0),
        )
    return Suite(name=name, description=description, source=source, **specs)


# --------------------------------------------------------------------------------------------
# Running
# --------------------------------------------------------------------------------------------

_STUDY_FUNCTIONS: Mapping[str, Callable[..., Any]] = {
    "theories": theories_compared,
    "three_link": three_link,
    "solvers": solvers_compared,
    "convergence": convergence,
    "joint_stiffness": joint_stiffness_sweep,
}


def run_suite(
    suite: Suite,
    *,
    run: Runner | None = None,
    on_study: Callable[[str], None] | None = None,
) -> SuiteData:
    """Run every declared study of ``suite`` in :data:`STUDY_ORDER`.

    Parameters
    ----------
    suite : Suite
    run : Runner, optional
        Default: serially in this process. Pass one runner to share its cache across studies.
    on_study : callable, optional
        Called with each study's name before it runs (to label a progress bar).

    Returns
    -------
    SuiteData
    """
    run = run or serial_runner()
    started = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    data: dict[str, Any] = dict.fromkeys(STUDY_ORDER)
    times: dict[str, float] = {}
    for name in suite.studies():
        if on_study is not None:
            on_study(name)
        t0 = time.perf_counter()
        data[name] = _STUDY_FUNCTIONS[name](getattr(suite, name), run=run)
        times[name] = time.perf_counter() - t0
    return SuiteData(suite=suite, run_time_s=times, started=started, **data)
