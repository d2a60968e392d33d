"""Frequency responses of one arm: the exact receptances from the dynamic stiffness matrix
(no modal truncation), overlaid with the modal superpositions of fem and exudyn (the kept
modes plus a static correction for the modes left out) and, where the arm allows it, with the
spectrum of an exudyn time-domain simulation of a small torque pulse.

The input is the motor torque across the first elastic joint (a point force at the tip when
every joint is rigid); the outputs are the tip's global y displacement, the root strain of
link 1 and, for a torque, the collocated joint angle, whose antiresonances are the natural
frequencies of the arm with that joint locked and interlace with its poles.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from flexmodes.channels import (
    Input,
    JointAngle,
    JointTorque,
    Output,
    PointForce,
    PointMotion,
    Strain,
)
from flexmodes.errors import SolverError
from flexmodes.modal import FrequencyResponse, exact_frequency_response, modal_model
from flexmodes.model import THEORIES, Manipulator, Theory
from flexmodes.results import ModalResult
from validation.checks import Check
from validation.runner import Failure, Runner, SolveTask, serial_runner
from validation.studies import FigurePlan, ParseContext, SectionPlan, Study
from validation.studies.base import StudyReader
from validation.tables import Table, cell

KEY = "frequency_response"
TITLE = "Frequency responses"
#: Structural loss factor of every link in the exact receptances drawn; the superpositions
#: use the modal damping ratio LOSS_FACTOR / 2, which gives the same resonance peaks.
LOSS_FACTOR = 0.01
#: Frequencies per decade of the drawn grid, which is refined around every natural frequency
#: and antiresonance: a resonance's half-power width is LOSS_FACTOR times its frequency, and
#: PEAK_POINTS points cover PEAK_WIDTHS such widths on each side.
POINTS_PER_DECADE = 120
PEAK_POINTS = 25
PEAK_WIDTHS = 4.0
#: The truncation check compares the undamped receptances below this fraction of the first
#: elastic natural frequency, where every solver's response is smooth.
LOW_BAND = 0.8
#: The superposition + static correction of the collocated pair (torque:J / angle:J, or the
#: tip force / tip displacement) against the exact receptance below LOW_BAND f_1, relative to
#: the largest exact response there. With the static correction R of the modes
#: left out taken at omega_r (0, or a small fraction of omega_1 for mechanisms), the error is
#: sum_{k>N} phi_k phi_k^T (omega^2 - omega_r^2) / ((omega_k^2 - omega^2)(omega_k^2 - omega_r^2)),
#: at most q^2 / (1 - q^2) |R| with q = LOW_BAND omega_1 / omega_{N+1}: the tolerance is that
#: bound times TRUNCATION_SAFETY, plus MESH_TERM for the discretisation (a frequency error
#: of 1e-6, the default meshes' promise, moves a receptance below LOW_BAND omega_1 by at most
#: 2e-6 / (1 - LOW_BAND^2) = 5.6e-6).
TRUNCATION_SAFETY = 2.0
MESH_TERM = 1e-5
#: Relative slack of the interlacing check: each antiresonance may touch a pole to this
#: fraction (a zero of the collocated receptance can coincide with a pole when a mode does
#: not move the joint).
INTERLACE_SLACK = 1e-9
#: The time-domain estimate is tried only when it needs at most this many time steps.
MAX_STEPS = 20_000
#: The pulse's peak torque turns its joint by about this, rad, quasi-statically.
PULSE_ROTATION = 1e-4
#: The time-domain estimate covers this many elastic modes.
PULSE_MODES = 3


@dataclass(frozen=True)
class FrfSpec:
    """What to compute.

    Attributes
    ----------
    base : Manipulator
    posture : tuple of float
        theta_2 ... theta_n, degrees.
    theory : str
    modes : int
        N, the modes the superpositions keep (rigid-body modes included).
    solvers : tuple of str
        The superposition solvers (``fem``, ``exudyn``).
    time_domain : bool
        Add exudyn's pulse spectrum where the arm allows it.
    """

    base: Manipulator
    posture: tuple[float, ...]
    theory: Theory = "timoshenko"
    modes: int = 10
    solvers: tuple[str, ...] = ("fem", "exudyn")
    time_domain: bool = True

    @property
    def arm(self) -> Manipulator:
        """The arm in its posture."""
        return self.base.with_angles(list(self.posture))


@dataclass(frozen=True)
class FrfCurve:
    """One response of the overlay.

    Attributes
    ----------
    label : str
    response : FrequencyResponse
    """

    label: str
    response: FrequencyResponse


@dataclass(frozen=True)
class FrfData:
    """What :func:`frequency_responses` returns.

    Attributes
    ----------
    spec : FrfSpec
    input : Input
    outputs : tuple of Output
    curves : tuple of FrfCurve
        The exact response first.
    poles_hz : ndarray, shape (k,)
        The exact natural frequencies in the drawn range.
    zeros_hz : ndarray, shape (k,)
        The exact antiresonances of the collocated pair (empty for a force input).
    truncation : dict
        Superposition solver -> (worst error, where, tolerance) of the undamped check.
    failures : tuple of str
    notes : tuple of str
    pulse_peaks_hz : ndarray, shape (p,)
        Peaks of the periodogram of exudyn's pulse response (empty if not run).
    pulse_resolution_hz : float
        Its frequency resolution, Hz (NaN if not run).
    """

    spec: FrfSpec
    input: Input
    outputs: tuple[Output, ...]
    curves: tuple[FrfCurve, ...]
    poles_hz: np.ndarray
    zeros_hz: np.ndarray
    truncation: dict[str, tuple[float, str, float]]
    failures: tuple[str, ...]
    notes: tuple[str, ...]
    pulse_peaks_hz: np.ndarray = field(default_factory=lambda: np.zeros(0))
    pulse_resolution_hz: float = math.nan


def channels(arm: Manipulator) -> tuple[Input, tuple[Output, ...]]:
    """The input and outputs drawn for ``arm`` (see the module's docstring)."""
    tip = PointMotion(arm.n_links + 1, "y")
    elastic = [i + 1 for i, j in enumerate(arm.joints) if not j.is_rigid]
    if elastic:
        return JointTorque(elastic[0]), (JointAngle(elastic[0]), tip, Strain(1))
    return PointForce(arm.n_links + 1, "y"), (tip, Strain(1))


def _grid(low_hz: float, high_hz: float, marks: np.ndarray) -> np.ndarray:
    """Circular frequencies from ``low_hz`` to ``high_hz``: log-spaced, refined around each of
    ``marks`` (Hz)."""
    n = max(50, int(POINTS_PER_DECADE * math.log10(high_hz / low_hz)))
    near = np.linspace(-PEAK_WIDTHS, PEAK_WIDTHS, PEAK_POINTS) * LOSS_FACTOR
    refined = (marks[marks > 0, None] * (1.0 + near)).ravel()
    f = np.concatenate([np.geomspace(low_hz, high_hz, n), refined])
    return 2.0 * math.pi * np.unique(f[(f >= low_hz) & (f <= high_hz)])


def _solved(outcome: Any, what: str, failures: list[str]) -> np.ndarray:
    if isinstance(outcome, ModalResult):
        return np.asarray(outcome.frequencies_hz, dtype=float)
    failures.append(f"{what}: {outcome.message if isinstance(outcome, Failure) else outcome}")
    return np.zeros(0)


def _interlace_violations(poles: np.ndarray, zeros: np.ndarray) -> tuple[int, str]:
    """How many antiresonances leave their interval [p_k, p_k+1], and the first one."""
    bad, first = 0, "-"
    for k, z in enumerate(zeros):
        if k + 1 >= poles.size:
            break
        lo, hi = poles[k], poles[k + 1]
        if not (lo * (1 - INTERLACE_SLACK) <= z <= hi * (1 + INTERLACE_SLACK)):
            bad += 1
            if first == "-":
                first = f"antiresonance {k + 1} at {z:.6g} Hz, poles {lo:.6g} and {hi:.6g} Hz"
    return bad, first


def _pulse(
    arm: Manipulator,
    spec: FrfSpec,
    joint: int,
    output: Output,
    poles: np.ndarray,
    compliance: float,
):
    """exudyn's pulse response (and what was run), or None and the reason it was not run.

    ``compliance`` is the quasi-static joint angle per unit torque, rad/(N m): the pulse's peak
    torque turns the joint by about PULSE_ROTATION (linear, yet well above the nonlinear
    solver's absolute tolerance: it stops at a thirtieth of that on the bundled arm).
    """
    elastic = poles[poles > 0]
    if not spec.time_domain:
        return None, "no time-domain estimate: time_domain = false"
    if spec.theory != "timoshenko" or elastic.size == 0:
        return None, "the time-domain estimate needs the Timoshenko theory and an elastic mode"
    # the first PULSE_MODES elastic modes: the trapezoidal rule's period error
    # (omega dt)^2 / 12 stays below 2e-3 at the highest, the resolution is f_1 / 20
    top = float(elastic[:PULSE_MODES][-1])
    step = 1.0 / (40.0 * top)
    # a whole number of steps (exudyn's solver stops short of a fractional last one)
    duration = step * math.ceil(20.0 / float(elastic[0]) / step)
    if duration / step > MAX_STEPS:
        return None, (
            f"the time-domain estimate was not run: it needs {duration / step:.3g} time steps "
            f"(frequencies {elastic[0]:.3g} to {top:.3g} Hz), more than {MAX_STEPS}"
        )
    from fem.exudyn_model import torque_pulse_response

    try:
        r = torque_pulse_response(
            arm,
            joint=joint,
            output=output,
            elements=4,
            duration=duration,
            step=step,
            pulse_width=0.25 / top,
            amplitude=PULSE_ROTATION / compliance,
        )
    except (ValueError, SolverError) as exc:
        return None, f"the time-domain estimate was not run: {exc}"
    return r, (
        f"exudyn time domain: a half-sine torque pulse of {0.25 / top:.3g} s over "
        f"{duration:.3g} s (step {step:.3g} s, 4 elements a link), resolution "
        f"{r.resolution_hz:.3g} Hz"
    )


@dataclass(frozen=True)
class _Superposition:
    """One solver's superposition: its drawn curve and its truncation check's numbers."""

    curve: FrfCurve
    error: float
    where: str
    tolerance: float


def _superposition(
    arm: Manipulator,
    spec: FrfSpec,
    solver: str,
    channels_: tuple[Input, tuple[Output, ...]],
    w: np.ndarray,
    w_low: np.ndarray,
    undamped: np.ndarray,
    q: float,
) -> _Superposition:
    """``solver``'s N-mode superposition on ``w`` (damped) and its undamped error on ``w_low``
    against ``undamped`` (the exact receptances there, shape (f, outputs, 1)), with the
    truncation bound at ``q`` = LOW_BAND f_1 / f_N+1."""
    inp, outs = channels_
    damped, plain = (
        modal_model(
            arm,
            solver=solver,
            theory=spec.theory,
            modes=spec.modes,
            inputs=(inp,),
            outputs=outs,
            damping=zeta,
            static_correction=True,
        )
        for zeta in (LOSS_FACTOR / 2, 0.0)
    )
    # the collocated pair only (outs[0]): its modal gains phi_k phi_k^T are >= 0, so the
    # truncation bound on |R| holds; other outputs' terms may cancel in R
    h = plain.frequency_response(w_low).H[:, 0, 0]
    ref = undamped[:, 0, 0]
    scale = float(np.abs(ref).max())
    err = np.abs(h - ref) / scale
    i = int(np.argmax(err))
    assert plain.residual is not None  # asked for: static_correction=True
    share = float(abs(plain.residual[0, 0])) / scale
    return _Superposition(
        curve=FrfCurve(
            f"{solver}, {spec.modes} modes + static correction", damped.frequency_response(w)
        ),
        error=float(err[i]),
        where=f"{outs[0].label} at {w_low[i] / (2 * math.pi):.4g} Hz",
        tolerance=float(MESH_TERM + TRUNCATION_SAFETY * q**2 / (1 - q**2) * share),
    )


def _pulse_curve(pulse: Any, inp: Input, output: Output, top_hz: float) -> FrfCurve:
    """exudyn's pulse spectrum up to ``top_hz`` as a curve of the overlay."""
    # an undamped record cut off after a finite time: the ratio of the spectra is exact only
    # at the peaks, which the check compares
    keep = (pulse.frequency_hz > 0) & (pulse.frequency_hz <= top_hz)
    response = FrequencyResponse(
        omega=2.0 * math.pi * pulse.frequency_hz[keep],
        H=pulse.H[keep].reshape(-1, 1, 1),
        inputs=(inp,),
        outputs=(output,),
        solver="exudyn",
        method="time domain",
    )
    return FrfCurve("exudyn time domain (pulse; its peaks)", response)


def _poles_and_zeros(
    spec: FrfSpec, arm: Manipulator, inp: Input, run: Runner, failures: list[str]
) -> tuple[np.ndarray, np.ndarray]:
    """The exact natural frequencies (N + 1 of them) and, for a joint torque, the
    antiresonances of the collocated pair (the arm with that joint locked), Hz."""
    tasks = [SolveTask(arm, "analytic", spec.theory, spec.modes + 1)]
    if isinstance(inp, JointTorque):
        locked = arm.with_joint_stiffness(inp.joint, None)
        tasks.append(SolveTask(locked, "analytic", spec.theory, spec.modes))
    outcomes = run(tasks)
    f_all = _solved(outcomes[0], "natural frequencies", failures)
    zeros = _solved(outcomes[1], "antiresonances", failures) if len(outcomes) > 1 else np.zeros(0)
    return f_all, zeros


def frequency_responses(spec: FrfSpec, *, run: Runner | None = None) -> FrfData:
    """The exact receptances and their superposition (and time-domain) estimates.

    Parameters
    ----------
    spec : FrfSpec
    run : Runner, optional
        Solves the exact natural frequencies and antiresonances.

    Returns
    -------
    FrfData
    """
    arm = spec.arm
    inp, outs = channels(arm)
    failures: list[str] = []
    notes: list[str] = []
    f_all, zeros = _poles_and_zeros(spec, arm, inp, run or serial_runner(), failures)
    elastic = f_all[f_all > 0]
    if elastic.size < 2:
        failures.append("fewer than two elastic modes: no frequency range to draw")
        return FrfData(spec, inp, outs, (), f_all, zeros, {}, tuple(failures), ())
    # drawn up to halfway between the last kept mode and the first left out
    beyond = f_all[spec.modes] if f_all.size > spec.modes else 1.2 * elastic[-1]
    poles = f_all[: spec.modes]
    w = _grid(
        0.05 * elastic[0],
        0.5 * (f_all[min(spec.modes, f_all.size) - 1] + beyond),
        np.concatenate([poles, zeros]),
    )
    exact = exact_frequency_response(
        arm, theory=spec.theory, inputs=(inp,), outputs=outs, omega=w, loss_factor=LOSS_FACTOR
    )
    curves = [FrfCurve(f"exact (loss factor {LOSS_FACTOR:g})", exact)]
    w_low = 2.0 * math.pi * np.linspace(0.0, LOW_BAND * elastic[0], 101)[1:]
    undamped = exact_frequency_response(
        arm, theory=spec.theory, inputs=(inp,), outputs=outs, omega=w_low
    ).H
    truncation: dict[str, tuple[float, str, float]] = {}
    for solver in spec.solvers:
        if solver == "exudyn" and spec.theory == "inextensible":
            notes.append("exudyn has no axially rigid link model: no superposition drawn")
            continue
        try:
            sup = _superposition(
                arm, spec, solver, (inp, outs), w, w_low, undamped, LOW_BAND * elastic[0] / beyond
            )
        except (SolverError, ValueError) as exc:
            failures.append(f"{solver} modal superposition: {exc}")
            continue
        curves.append(sup.curve)
        truncation[solver] = (sup.error, sup.where, sup.tolerance)
    peaks, resolution = np.zeros(0), math.nan
    if isinstance(inp, JointTorque):
        compliance = float(abs(undamped[0, 0, 0]))
        pulse, note = _pulse(arm, spec, inp.joint, outs[0], poles, compliance)
        notes.append(note)
        if pulse is not None:
            top = 1.05 * float(elastic[:PULSE_MODES][-1])
            curves.append(_pulse_curve(pulse, inp, outs[0], top))
            peaks, resolution = pulse.peaks_hz, float(pulse.resolution_hz)
    elif spec.time_domain:
        notes.append("no time-domain estimate: it needs a motor torque across an elastic joint")
    else:
        notes.append("no time-domain estimate: time_domain = false")
    return FrfData(
        spec,
        inp,
        outs,
        tuple(curves),
        poles,
        zeros,
        truncation,
        tuple(failures),
        tuple(notes),
        peaks,
        resolution,
    )


def parse(r: StudyReader, t: Mapping[str, Any], ctx: ParseContext) -> FrfSpec:
    """The ``[frequency_response]`` table of a study file."""
    base = r.case(t, KEY)
    default = list(base.angles_deg[1:])
    posture = r.posture(t.get("posture", default), f"{KEY}.posture", base)
    solvers = r.choices(t, "solvers", KEY, ("fem", "exudyn"), ("fem", "exudyn"))
    return FrfSpec(
        base=base,
        posture=posture,
        theory=r.choice(t, "theory", KEY, THEORIES, "timoshenko"),
        modes=r.integer(t, "modes", KEY, ctx.modes, 2),
        solvers=solvers,
        time_domain=r.flag(t, "time_domain", KEY, True),
    )


def checks(data: FrfData) -> list[Check]:
    """The superpositions against the exact receptance, and the interlacing of the
    collocated pair's poles and zeros."""
    out = []
    for solver, (value, where, tol) in data.truncation.items():
        out.append(
            Check(
                study=KEY,
                name=f"{solver} modal superposition equals the exact receptance below the "
                "first resonance",
                quantity=f"max |H_N - H| / max |H| of {data.outputs[0].label} / "
                f"{data.input.label} below {LOW_BAND:g} f_1 (undamped)",
                sense="<=",
                tolerance=tol,
                reason="below the first resonance the modes left out act quasi-statically and "
                "the static correction R supplies them; what remains of a collocated pair is at "
                "most q^2 / (1 - q^2) |R| with q = 0.8 f_1 / f_N+1 (tolerance: twice that) "
                "plus 1e-5 for the mesh "
                "(docs/MODAL_MODELS.md)",
                value=value,
                worst_case=where,
                compared=100,
                failures=data.failures,
            )
        )
    if data.pulse_peaks_hz.size:
        elastic = data.poles_hz[data.poles_hz > 0][:PULSE_MODES]
        p = data.pulse_peaks_hz
        values = [
            (float(abs(p[np.argmin(np.abs(p - f))] - f)), f"mode at {f:.6g} Hz") for f in elastic
        ]
        value, where = max(values)
        out.append(
            Check(
                study=KEY,
                name="exudyn's time-domain spectrum peaks at the exact natural frequencies",
                quantity=f"max |f_peak - f| over the first {elastic.size} elastic modes, Hz",
                sense="<=",
                tolerance=data.pulse_resolution_hz,
                reason="a record of duration T resolves frequencies to 1 / T; the coarse mesh "
                "(4 elements a link) and the trapezoidal rule's period error (below 2e-3 at "
                "the highest mode compared) stay inside that (tests/fem/test_modal_models.py)",
                value=value,
                worst_case=where,
                compared=elastic.size,
                failures=data.failures,
            )
        )
    if isinstance(data.input, JointTorque) and data.zeros_hz.size:
        bad, first = _interlace_violations(data.poles_hz, data.zeros_hz)
        out.append(
            Check(
                study=KEY,
                name=f"Poles and antiresonances of torque:{data.input.joint} / "
                f"angle:{data.input.joint} interlace",
                quantity="antiresonances outside their interval between two poles",
                sense="<=",
                tolerance=0.0,
                reason="the antiresonances of a collocated pair are the natural frequencies "
                "of the arm with that joint locked, which interlace with the arm's own "
                "(Rayleigh's theorem on a constraint; tests/analytic/test_modal_closed_forms.py)",
                value=float(bad),
                worst_case=first,
                compared=int(min(data.zeros_hz.size, data.poles_hz.size - 1)),
                failures=data.failures,
                value_format=".0f",
            )
        )
    return out


def _table(data: FrfData) -> Table:
    rows = []
    for k, p in enumerate(data.poles_hz):
        z = data.zeros_hz[k] if k < data.zeros_hz.size else math.nan
        rows.append((k + 1, cell(p), cell(z)))
    return Table(
        key=f"{KEY}_poles_zeros",
        title="Poles and antiresonances",
        columns=("k", "natural frequency (Hz)", "antiresonance (Hz)"),
        rows=tuple(rows),
        formats=("d", ".6g", ".6g"),
        caption="Exact natural frequencies of the arm and, for a joint torque, the exact "
        "antiresonances of the collocated joint angle (the arm with that joint locked).",
    )


def _data_table(data: FrfData) -> Table:
    """Every curve at every frequency, magnitude and phase (written to data/ only)."""
    rows = []
    for c in data.curves:
        r = c.response
        for o in r.outputs:
            h = r.pair(o, data.input)
            rows += [
                (c.label, o.label, cell(f), cell(abs(x)), cell(math.degrees(np.angle(x))))
                for f, x in zip(r.frequency_hz, h, strict=True)
            ]
    return Table(
        key=f"{KEY}_curves",
        title="Frequency responses (every curve)",
        columns=("curve", "output", "frequency (Hz)", "magnitude", "phase (deg)"),
        rows=tuple(rows),
        formats=("", "", ".6g", ".6e", ".2f"),
        show=False,
    )


def section(data: FrfData, checks_: Sequence[Check]) -> SectionPlan:
    """One overlay per output, the poles and zeros, the notes."""
    from validation.frf_plots import frf_figure

    s = data.spec
    responses = [c.response for c in data.curves]
    labels = [c.label for c in data.curves]
    figures = []
    for o in data.outputs:
        have = [(r, lab) for r, lab in zip(responses, labels, strict=True) if o in r.outputs]
        figures.append(
            FigurePlan(
                f"{KEY}_{o.label.replace(':', '_')}",
                f"{o.label} / {data.input.label}",
                f"The receptance {o.label} ({o.unit}) per unit {data.input.label} "
                f"({data.input.unit}), {s.theory}, posture "
                f"({', '.join(f'{a:g}' for a in s.posture)}) deg: exact from the dynamic "
                "stiffness matrix (solid) and the modal superpositions (dashed); grey lines: "
                "natural frequencies, dotted: antiresonances of the collocated pair.",
                functools.partial(
                    frf_figure,
                    [r for r, _ in have],
                    labels=[lab for _, lab in have],
                    output=o,
                    input=data.input,
                    poles_hz=data.poles_hz,
                    zeros_hz=data.zeros_hz,
                    log_frequency=True,
                ),
            )
        )
    text = (
        f"Receptances of {s.base.name} to {data.input.label} ({data.input.unit}): the exact "
        f"ones from the dynamic stiffness matrix (no modal truncation, a structural loss "
        f"factor {LOSS_FACTOR:g} on every link), and the modal superpositions of "
        f"{s.modes} modes with a static correction (modal damping {LOSS_FACTOR / 2:g})."
    )
    return SectionPlan(
        text=text,
        tables=(_table(data), _data_table(data)) if data.curves else (_table(data),),
        figures=tuple(figures) if data.curves else (),
        notes=data.notes + data.failures,
    )


STUDY = Study(
    key=KEY,
    title=TITLE,
    part="results",
    order=45,
    keys=("case", "posture", "theory", "modes", "solvers", "time_domain"),
    parse=parse,
    run=lambda spec, run=None: frequency_responses(spec, run=run),
    planned=lambda spec: 2,
    checks=checks,
    section=section,
)
