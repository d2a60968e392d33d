"""The cross-checks of a report: each a tolerance, its reason, pass or fail, the worst case.

A :class:`Check` is computed from the data of one study (each study module of
:mod:`validation.studies` has its own check functions). The tolerances shared by several
studies are the named constants here, each with the reason a reader of the report is given:
the test or document of this repository that shows the promise it rests on.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import NamedTuple

from validation.compare import ModePairing
from validation.runner import Failure

#: The exact solver refines each root to 1e-12 relative; inequalities that hold exactly in
#: theory are checked with a thousand times that as slack.
THEORY_ORDER_SLACK = 1e-9

#: fem's default mesh gives the first 10 frequencies of the bundled cases within 1e-6 of the
#: converged value.
FEM_REL_TOL = 1e-6

#: exudyn's default mesh gives them within 1e-5.
EXUDYN_REL_TOL = 1e-5

#: The two exact methods agree to 1e-9 relative.
PAPER_REL_TOL = 1e-9

#: Shapes as accurate as the frequencies' square root (~1e-3 at the default meshes) give
#: 1 - MAC ~ 1e-6; 0.99 leaves room for close modes that mix slightly, while a wrongly paired
#: or wrong mode has MAC far below 0.9.
SHAPE_MAC_TOL = 0.99

#: The two exact methods share one shape sampler, so their modes agree to round-off.
PAPER_MAC_TOL = 0.999999

#: Fitted log-log slope of each mode's error against elements per link must reach this.
MIN_ORDER: dict[str, float] = {"fem": 3.5, "exudyn": 3.5}

#: A stiffer joint spring can only raise each ordered frequency (Rayleigh's theorem for a
#: stiffened system); a fall between grid points larger than the exact solver's accuracy
#: would be an error.
SWEEP_MONOTONE_SLACK = 1e-9

#: At k_max the joint spring takes a share of about (EI / (k L)) M_joint^2 / <M^2>, at most
#: ~4 EI / (k L), of a mode's strain energy, and lowers the frequency by about half of it;
#: each case's shift |f(k_max) - f_rigid| / f_rigid is bounded by this factor times its
#: EI / (k_max L) (a margin of 5 over the estimate) ...
RIGID_LIMIT_FACTOR = 10.0
#: ... but not below the exact solver's round-off (1e-12 relative, with a margin).
RIGID_LIMIT_FLOOR = 1e-9

#: Why each tolerance is what it is, in words for the reader of a report; each names the
#: test or document of the repository that shows it.
REASONS: dict[str, str] = {
    "theory_order": "Euler-Bernoulli is Timoshenko with the shear strain constrained to zero "
    "and the rotary inertia removed, and the inextensible theory is Euler-Bernoulli with the "
    "axial strain constrained to zero; each constraint raises every ordered eigenvalue "
    "(Courant-Fischer), so f_T,i <= f_EB,i <= f_inext,i exactly (docs/FORMULATION.md); "
    "slack: 1000 x the exact solver's root accuracy of 1e-12",
    "fem": "fem's default mesh gives the first 10 frequencies of every bundled case within "
    "1e-6 of converged in all three theories (tests/fem/test_default_mesh.py); on an arm "
    "outside that set the solver's own error estimate says whether it holds",
    "exudyn": "exudyn's default mesh rule keeps the first 10 frequencies of every bundled case "
    "within 1e-5 of the exact solver (tests/fem/test_exudyn_default_mesh.py)",
    "paper": "the seed paper's characteristic matrix and the dynamic stiffness share only "
    "the member basis, and agree to 1e-9 on every bundled case, theory and posture "
    "(tests/analytic/test_methods_agree.py)",
    "shape_mac": "shapes as accurate as the square root of the frequency error give "
    "1 - MAC ~ 1e-6; 0.99 leaves room for close modes that mix slightly, while a wrong or "
    "wrongly paired mode has a MAC far below 0.9",
    "paper_mac": "both exact methods sample their shapes with the same exact shape "
    "functions, so the modes agree to round-off (tests/analytic/test_methods_agree.py)",
    "fem_order": "cubic Hermite bending, the interdependent Timoshenko element and the "
    "quadratic axial field all converge as h^4; the slope of every mode is asserted >= 3.5 "
    "in tests/fem/test_convergence.py",
    "exudyn_order": "the 3-node (quadratic) GE2D and the cubic ANCF cable converge as h^4 in "
    "frequency (tests/fem/test_exudyn_closed_forms.py)",
    "monotone": "a stiffer spring raises every ordered eigenvalue (Rayleigh's theorem for a "
    "stiffened system); slack: 1000 x the exact solver's root accuracy",
}


@dataclass(frozen=True)
class Check:
    """One cross-check of the summary.

    Attributes
    ----------
    study : str
        The study it belongs to.
    name : str
        What is checked, in words.
    quantity : str
        The number compared with the tolerance.
    sense : str
        ``"<="`` (value must not exceed the tolerance) or ``">="``.
    tolerance : float
    reason : str
        Why the tolerance is what it is.
    value : float
        The worst value over everything compared (NaN if nothing was).
    worst_case : str
        Where the worst value occurs.
    compared : int
        How many values were compared.
    failures : tuple of str
        Solves that failed (each fails the check).
    exceptions : str
        What is left out on purpose, and why.
    value_format : str
        Format spec to show the value and tolerance with (MAC needs many nines).
    """

    study: str
    name: str
    quantity: str
    sense: str
    tolerance: float
    reason: str
    value: float
    worst_case: str
    compared: int
    failures: tuple[str, ...] = ()
    exceptions: str = ""
    value_format: str = ".3g"

    @property
    def passed(self) -> bool:
        """Compared something, no solve failed, and the worst value meets the tolerance."""
        if self.compared == 0 or self.failures or not math.isfinite(self.value):
            return False
        if self.sense == "<=":
            return self.value <= self.tolerance
        return self.value >= self.tolerance


class Worst(NamedTuple):
    """The worst of a set of (value, where) pairs."""

    value: float  #: NaN when no value is finite
    where: str  #: "-" when no value is finite
    compared: int  #: the finite values compared


def worst(values: Iterable[tuple[float, str]], *, largest: bool) -> Worst:
    """The worst (largest or smallest) of (value, where) pairs, NaN values skipped."""
    items = [(v, w) for v, w in values if math.isfinite(v)]
    if not items:
        return Worst(math.nan, "-", 0)
    pick: Callable = max if largest else min
    v, w = pick(items, key=lambda it: it[0])
    return Worst(float(v), w, len(items))


def explain(failures: Iterable[Failure]) -> tuple[str, ...]:
    """One line per failed solve."""
    return tuple(f.describe() for f in failures)


def order_check(
    *,
    study: str,
    low: str,
    high: str,
    excess: Iterable[tuple[float, str]],
    failures: Iterable[Failure],
) -> Check:
    """The min-max ordering f_low,i <= f_high,i of two theories' exact frequencies.

    Parameters
    ----------
    study : str
    low, high : str
        The theories, ``low`` the one with the weaker constraint.
    excess : iterable of (value, where)
        (f_low - f_high) / f_high of every compared mode.
    failures : iterable of Failure
        Failed exact solves.
    """
    value, where, n = worst(excess, largest=True)
    return Check(
        study=study,
        name=f"{THEORY_NAMES.get(low, low)} frequencies are not above "
        f"{THEORY_NAMES.get(high, high)} ones",
        quantity=f"max (f_{low} - f_{high}) / f_{high}",
        sense="<=",
        tolerance=THEORY_ORDER_SLACK,
        reason=REASONS["theory_order"],
        value=value,
        worst_case=where,
        compared=n,
        failures=explain(dict.fromkeys(failures)),
    )


#: Theories as written in sentences.
THEORY_NAMES = {
    "timoshenko": "Timoshenko",
    "euler-bernoulli": "Euler-Bernoulli",
    "inextensible": "inextensible",
}

#: Pairs of theories whose exact frequencies are ordered (the weaker constraint first).
ORDERED_THEORIES: tuple[tuple[str, str], ...] = (
    ("timoshenko", "euler-bernoulli"),
    ("euler-bernoulli", "inextensible"),
)


class Tolerances(NamedTuple):
    """The tolerances of a solver compared with the exact one, each with its reason."""

    frequency: float  #: relative frequency difference
    frequency_reason: str
    mac: float  #: lowest MAC of paired modes
    mac_reason: str


def candidate_tolerances(solver: str, method: str | None) -> Tolerances:
    """The frequency and MAC tolerances of ``solver`` compared with the exact one."""
    if solver == "fem":
        return Tolerances(FEM_REL_TOL, REASONS["fem"], SHAPE_MAC_TOL, REASONS["shape_mac"])
    if solver == "exudyn":
        return Tolerances(EXUDYN_REL_TOL, REASONS["exudyn"], SHAPE_MAC_TOL, REASONS["shape_mac"])
    return Tolerances(PAPER_REL_TOL, REASONS["paper"], PAPER_MAC_TOL, REASONS["paper_mac"])


def pairing_checks(
    *,
    study: str,
    label: str,
    solver: str,
    method: str | None,
    pairings: Iterable[tuple[str, ModePairing]],
    failures: Iterable[Failure],
    scope: str,
    exceptions: str = "",
) -> list[Check]:
    """A candidate's worst frequency difference and worst MAC against the exact solver.

    Parameters
    ----------
    study : str
    label : str
        The candidate as shown (``fem``, ``analytic/paper``, ``fem (16/link)``).
    solver, method : str
        What it is (for its tolerances, :func:`candidate_tolerances`).
    pairings : iterable of (where, ModePairing)
        The candidate's modes (``a``) paired with the exact ones (``b``), and where.
    failures : iterable of Failure
        Failed solves of either side.
    scope : str
        What was compared, for the check's name (e.g. the theories).
    exceptions : str
        What is left out on purpose, and why.
    """
    ftol, freason, mtol, mreason = candidate_tolerances(solver, method)
    fails = explain(dict.fromkeys(failures))
    freq_values, mac_values = [], []
    for where, p in pairings:
        for k in range(p.n_pairs):
            mode = int(p.index_b[k]) + 1
            rel = abs(float(p.delta_percent[k])) / 100.0
            freq_values.append((rel, f"{where}, mode {mode}"))
            mac_values.append((float(p.mac_paired[k]), f"{where}, mode {mode}"))
        for k in p.unpaired_b:
            mac_values.append((0.0, f"{where}, exact mode {int(k) + 1} unpaired"))
    fv, fw, fn = worst(freq_values, largest=True)
    mv, mw, mn = worst(mac_values, largest=False)
    return [
        Check(
            study=study,
            name=f"{label} frequencies match the exact ones ({scope})",
            quantity="max |f - f_exact| / f_exact over MAC-paired modes",
            sense="<=",
            tolerance=ftol,
            reason=freason,
            value=fv,
            worst_case=fw,
            compared=fn,
            failures=fails,
            exceptions=exceptions,
        ),
        Check(
            study=study,
            name=f"{label} mode shapes match the exact ones ({scope})",
            quantity="min MAC of paired modes",
            sense=">=",
            tolerance=mtol,
            reason=mreason,
            value=mv,
            worst_case=mw,
            compared=mn,
            failures=fails,
            exceptions=exceptions,
            value_format=".7f",
        ),
    ]
