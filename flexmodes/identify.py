"""Model updating: fit chosen case parameters to measured natural frequencies.

The free parameters (case-file keys, 0-based: ``joints[1].stiffness``, ``links[2].tip_mass``,
``links[0].tip_inertia``, ``joints[2].angle_deg``) are fitted by
:func:`scipy.optimize.least_squares` (trust-region reflective, bounds p >= 0 for
stiffnesses, masses and inertias) to the measured frequencies, weighted by their scatter,
with the exact frequencies and their exact derivatives (:mod:`analytic.sensitivity`) as
residuals and Jacobian. Each parameter is scaled by its starting value (or a natural scale
where that is 0), so that the Jacobian's columns are comparable.

Confidence intervals: with J the Jacobian of the weighted residuals r_k = (f_k - f_meas,k) /
s_k at the solution, the covariance of the parameters is (J^T J)^{-1} times sigma^2
(docs/FORMULATION.md (Q.8)). With the
scatter s_k given (``std_hz``), sigma = 1. Without it the measurements are taken to share one
relative scatter (s_k = f_meas,k times an unknown fraction, as the errors of a frequency
estimate are), and sigma = sqrt(sum r^2 / (k - p)) is that fraction, from the residuals. The
95 % interval is the value -+ z sqrt(C_jj), z the normal quantile 1.96 (known scatter) or
Student's t with k - p degrees of freedom.

A parameter the measured frequencies cannot determine (a zero or dependent column of the
Jacobian at the start: theta_1, more parameters than modes, two parameters that act alike) is
refused before fitting, with the key named (:class:`~flexmodes.errors.CaseError`).
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from scipy import optimize, stats

from flexmodes.errors import CaseError
from flexmodes.model import Manipulator, Theory

#: A Jacobian (of weighted residuals, scaled parameters) whose smallest singular value is
#: below this fraction of its largest leaves a parameter combination that the frequencies do
#: not determine: a change of 1 in it moves the residuals by less than 1e-8 of the best
#: determined one's, below the accuracy of measured frequencies by far.
IDENTIFIABLE_RCOND = 1e-8

#: A reduced chi-square sum(r^2) / (k - p) of the weighted residuals above this is flagged: for
#: k - p = 1 its chance under the stated scatter is below 0.1 % (chi-square quantile 10.8).
CHI2_WARN = 10.8

#: Normal quantile of a two-sided 95 % interval.
Z95 = 1.959963984540054

_COMMAND_LINE = "<command line>"


@dataclass(frozen=True)
class Measured:
    """Measured natural frequencies.

    Attributes
    ----------
    mode : ndarray of int, shape (k,)
        1-based number of the model mode each is paired with (ascending frequency).
    frequency_hz : ndarray, shape (k,)
    std_hz : ndarray, shape (k,), or None
        Standard deviation of each measurement (its scatter), Hz.
    """

    mode: np.ndarray
    frequency_hz: np.ndarray
    std_hz: np.ndarray | None = None


def read_measured(path: str | Path) -> Measured:
    """Read a CSV with the header ``mode,frequency_hz`` and an optional ``std_hz`` column.

    Raises
    ------
    CaseError
        Naming the file, the row and column, what was found and what is allowed.
    """
    source = str(path)
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            rows = list(csv.reader(fh))
    except (OSError, UnicodeDecodeError) as exc:
        raise CaseError(
            source, "", f"a file that cannot be read ({exc})", "a UTF-8 CSV file"
        ) from None
    rows = [r for r in rows if any(c.strip() for c in r)]
    if not rows:
        raise CaseError(source, "header", "an empty file", "mode,frequency_hz[,std_hz]")
    header = [c.strip() for c in rows[0]]
    if header[:2] != ["mode", "frequency_hz"] or header[2:] not in ([], ["std_hz"]):
        raise CaseError(source, "header", repr(",".join(header)), "mode,frequency_hz[,std_hz]")
    modes, freqs, stds = [], [], []
    for n, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise CaseError(source, f"row {n}", f"{len(row)} columns", f"{len(header)} columns")
        try:
            mode = int(row[0])
        except ValueError:
            raise CaseError(source, f"row {n}.mode", repr(row[0]), "an integer >= 1") from None
        if mode < 1:
            raise CaseError(source, f"row {n}.mode", repr(row[0]), "an integer >= 1")
        vals = []
        for name, text in zip(header[1:], row[1:], strict=True):
            try:
                v = float(text)
            except ValueError:
                v = math.nan
            if not (math.isfinite(v) and v > 0):
                raise CaseError(source, f"row {n}.{name}", repr(text), "a finite number > 0")
            vals.append(v)
        modes.append(mode)
        freqs.append(vals[0])
        if len(vals) > 1:
            stds.append(vals[1])
    if not modes:
        raise CaseError(source, "rows", "no measurement", "at least one row after the header")
    if len(set(modes)) != len(modes):
        raise CaseError(source, "mode", "a mode given twice", "each mode at most once")
    return Measured(
        mode=np.array(modes, dtype=int),
        frequency_hz=np.array(freqs),
        std_hz=np.array(stds) if stds else None,
    )


@dataclass(frozen=True)
class MeasuredShapes:
    """Measured mode shapes at sensor points.

    Attributes
    ----------
    mode : ndarray of int, shape (k,)
        The measured modes' labels (the ``mode`` column of the frequency file).
    link : ndarray of int, shape (s,)
        1-based link of each sensor point.
    x : ndarray, shape (s,)
        Its abscissa on the link, m.
    values : ndarray, shape (k, s, 2)
        Measured global (x, y) displacement of each mode at each point (any scale).
    """

    mode: np.ndarray
    link: np.ndarray
    x: np.ndarray
    values: np.ndarray


def read_shapes(path: str | Path, manipulator: Manipulator) -> MeasuredShapes:
    """Read a CSV with the header ``mode,link,x_m,ux,uy`` (one row per mode and sensor
    point; every mode at the same points, ``link`` 1-based, ``x_m`` in [0, L])."""
    source = str(path)
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            rows = [r for r in csv.reader(fh) if any(c.strip() for c in r)]
    except (OSError, UnicodeDecodeError) as exc:
        raise CaseError(
            source, "", f"a file that cannot be read ({exc})", "a UTF-8 CSV file"
        ) from None
    want = ["mode", "link", "x_m", "ux", "uy"]
    if not rows or [c.strip() for c in rows[0]] != want:
        head = ",".join(rows[0]) if rows else "an empty file"
        raise CaseError(source, "header", repr(head), ",".join(want))
    table: dict[int, dict[tuple[int, float], tuple[float, float]]] = {}
    for n, row in enumerate(rows[1:], start=2):
        try:
            mode, link = int(row[0]), int(row[1])
            x, ux, uy = float(row[2]), float(row[3]), float(row[4])
        except (ValueError, IndexError):
            raise CaseError(
                source, f"row {n}", repr(",".join(row)), "mode,link integers; x_m,ux,uy numbers"
            ) from None
        if not 1 <= link <= manipulator.n_links or not (
            0.0 <= x <= manipulator.links[link - 1].length
        ):
            raise CaseError(
                source,
                f"row {n}",
                f"link {link} at x_m = {x!r}",
                f"a link in 1..{manipulator.n_links} and x_m in [0, L] of that link",
            )
        if not (math.isfinite(ux) and math.isfinite(uy)):
            raise CaseError(source, f"row {n}", repr(",".join(row)), "finite ux, uy")
        table.setdefault(mode, {})[(link, x)] = (ux, uy)
    if not table:
        raise CaseError(source, "rows", "no measurement", "at least one row after the header")
    points = sorted(next(iter(table.values())))
    if any(sorted(v) != points for v in table.values()):
        raise CaseError(source, "points", "modes measured at different points", "the same points")
    modes = sorted(table)
    values = np.array([[table[m][p] for p in points] for m in modes])
    return MeasuredShapes(
        mode=np.array(modes, dtype=int),
        link=np.array([p[0] for p in points], dtype=int),
        x=np.array([p[1] for p in points]),
        values=values,
    )


class MacPairs(NamedTuple):
    """Measured modes paired with model modes, in the order of ``measured.mode``."""

    model_mode: np.ndarray  #: int, shape (k,): the 1-based model mode of each measured one
    mac: np.ndarray  #: shape (k,): the MAC of each pair


def pair_by_mac(
    manipulator: Manipulator,
    measured: Measured,
    shapes: MeasuredShapes,
    *,
    theory: Theory = "timoshenko",
    candidates: int | None = None,
) -> MacPairs:
    """Pair each measured mode with a model mode by the MAC (docs/FORMULATION.md (M.1)) of
    their shapes at the sensor points (a one-to-one assignment maximising the total MAC,
    scipy's linear_sum_assignment).

    Returns
    -------
    MacPairs
        ``model_mode``, ndarray of int, shape (k,): the 1-based model mode of each measured
        one (in the order of ``measured.mode``); ``mac``, shape (k,): the MAC of each pair.
    """
    from scipy.optimize import linear_sum_assignment

    from analytic.modal import displacements_at

    missing = sorted(set(measured.mode.tolist()) - set(shapes.mode.tolist()))
    if missing:
        raise CaseError(
            _COMMAND_LINE,
            "--measured-shapes",
            f"no shape for measured mode(s) {missing}",
            "a shape for every measured frequency",
        )
    count = candidates or 2 * int(measured.mode.size) + 2
    model = displacements_at(
        manipulator, theory=theory, modes=count, link=shapes.link, x=shapes.x
    ).reshape(count, -1)
    rows = [int(np.flatnonzero(shapes.mode == m)[0]) for m in measured.mode]
    meas = shapes.values[rows].reshape(len(rows), -1)
    num = (meas @ model.T) ** 2
    den = np.einsum("ip,ip->i", meas, meas)[:, None] * np.einsum("jp,jp->j", model, model)
    mac = num / np.where(den > 0, den, 1.0)
    r, c = linear_sum_assignment(-mac)
    order = np.argsort(r)
    return MacPairs(c[order] + 1, mac[r[order], c[order]])


@dataclass(frozen=True)
class Fitted:
    """One fitted parameter: its key, starting and fitted value, standard error and 95 %
    confidence interval (units of the key: N m/rad, kg, kg m^2, degrees)."""

    key: str
    initial: float
    value: float
    std: float
    ci95: tuple[float, float]


@dataclass(frozen=True)
class Identification:
    """The result of :func:`identify`.

    Attributes
    ----------
    manipulator : Manipulator
        The case with the fitted values.
    fitted : tuple of Fitted
    measured : Measured
    model_hz : ndarray, shape (k,)
        The fitted model's frequencies of the measured modes.
    residuals_hz : ndarray, shape (k,)
        model - measured.
    sigma : float
        The scatter the intervals use: 1 (weighted residuals, known scatter) or the relative
        scatter estimated from the residuals.
    dof : int
        k - p.
    message : str
        least_squares' message.
    nfev : int
    mac : ndarray, shape (k,), or None
        With measured shapes: the MAC of each measured mode with its model partner (at the
        start, where the pairs are made; the model mode numbers are in ``model_mode``).
    model_mode : ndarray of int, shape (k,)
        The 1-based model mode paired with each measured one.
    warnings : tuple of str
        When the fitted residuals exceed the given scatter (reduced chi-square above
        :data:`CHI2_WARN`): the model does not explain the measurements, and intervals that
        assume the scatter are too narrow.
    """

    manipulator: Manipulator
    fitted: tuple[Fitted, ...]
    measured: Measured
    model_hz: np.ndarray
    residuals_hz: np.ndarray
    sigma: float
    dof: int
    message: str
    nfev: int
    model_mode: np.ndarray | None = None
    mac: np.ndarray | None = None
    warnings: tuple[str, ...] = ()

    def to_dict(self) -> dict:
        """The ``fitted``, ``residuals_hz`` ... part of ``flexmodes identify --json``."""
        return {
            "fitted": {
                f.key: {
                    "value": f.value,
                    "ci95": [_finite(f.ci95[0]), _finite(f.ci95[1])],
                    "std": _finite(f.std),
                    "initial": f.initial,
                }
                for f in self.fitted
            },
            "measured": [
                {"mode": int(m), "frequency_hz": float(v)}
                for m, v in zip(self.measured.mode, self.measured.frequency_hz, strict=True)
            ],
            "model_hz": [float(v) for v in self.model_hz],
            "model_mode": None if self.model_mode is None else [int(v) for v in self.model_mode],
            "mac": None if self.mac is None else [float(v) for v in self.mac],
            "residuals_hz": [float(v) for v in self.residuals_hz],
            "sigma": self.sigma,
            "dof": self.dof,
            "optimizer": {"message": self.message, "nfev": self.nfev},
            "warnings": list(self.warnings),
        }


def _finite(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


def parameter_value(manipulator: Manipulator, key: str) -> float:
    """The current value of a parameter key (a rigid joint's stiffness has none)."""
    from analytic.sensitivity import parse_key

    p = parse_key(key, manipulator)
    owner = manipulator.joints[p.index] if key.startswith("joints") else manipulator.links[p.index]
    value = getattr(owner, p.kind)
    if value is None:
        raise ValueError(f"{key}: the joint is rigid; only an elastic joint's stiffness is fitted")
    return float(value)


def with_parameter(manipulator: Manipulator, key: str, value: float) -> Manipulator:
    """A new manipulator with parameter ``key`` set to ``value``."""
    from analytic.sensitivity import parse_key

    p = parse_key(key, manipulator)
    change: dict[str, Any] = {p.kind: float(value)}
    if key.startswith("joints"):
        joints = list(manipulator.joints)
        joints[p.index] = replace(joints[p.index], **change)
        return replace(manipulator, joints=tuple(joints))
    links = list(manipulator.links)
    links[p.index] = replace(links[p.index], **change)
    return replace(manipulator, links=tuple(links))


def _scale(manipulator: Manipulator, key: str, value: float) -> float:
    """The parameter's unit of change: its own size, or a natural one where it is 0."""
    if value != 0.0:
        return abs(value)
    kind = key.split(".")[1]
    index = int(key[key.index("[") + 1 : key.index("]")])
    link = manipulator.links[index]
    if kind == "stiffness":
        return link.EI / link.length
    if kind == "tip_mass":
        return link.mass
    if kind == "tip_inertia":
        return link.mass * link.length**2
    return 1.0  # degrees


def identify(
    manipulator: Manipulator,
    measured: Measured,
    free: Sequence[str],
    *,
    theory: Theory = "timoshenko",
    shapes: MeasuredShapes | None = None,
) -> Identification:
    """Fit the parameters ``free`` of ``manipulator`` to ``measured`` frequencies.

    Parameters
    ----------
    manipulator : Manipulator
        The case, whose values of the free parameters are the starting point.
    measured : Measured
    free : sequence of str
        Case-file keys (0-based), e.g. ``("joints[1].stiffness", "links[2].tip_mass")``.
    theory : str
    shapes : MeasuredShapes, optional
        Measured shapes: each measured frequency is then paired with the model mode whose
        shape matches it best (:func:`pair_by_mac`, at the start) instead of by its number.

    Raises
    ------
    CaseError
        ``--free`` naming the key: unknown, a rigid joint's stiffness, given twice, or one
        the frequencies cannot determine.

    Examples
    --------
    The payload of a strip recovered from its first three frequencies (the exact ones, with a
    stated scatter of 0.1 %):

    >>> import numpy as np
    >>> import analytic
    >>> from flexmodes import Joint, Link, Manipulator, Material, Rectangle
    >>> from flexmodes.identify import Measured, identify
    >>> steel = Material(youngs_modulus=210e9, density=7800.0, poisson_ratio=0.3)
    >>> def arm(mass):
    ...     link = Link(length=1.0, material=steel, section=Rectangle(width=0.02, thickness=0.01),
    ...                 tip_mass=mass)
    ...     return Manipulator(name="strip", links=(link,), joints=(Joint(),))
    >>> f = analytic.solve(arm(0.4), modes=3).frequencies_hz
    >>> measured = Measured(mode=np.array([1, 2, 3]), frequency_hz=f, std_hz=1e-3 * f)
    >>> fit = identify(arm(1.0), measured, ["links[0].tip_mass"]).fitted[0]
    >>> print(f"{fit.key} = {fit.value:.4f} kg, 95 % in [{fit.ci95[0]:.3f}, {fit.ci95[1]:.3f}]")
    links[0].tip_mass = 0.4000 kg, 95 % in [0.397, 0.403]
    """
    params = _free_parameters(manipulator, free)
    mac = None
    model_mode = measured.mode.copy()
    if shapes is not None:
        model_mode, mac = pair_by_mac(manipulator, measured, shapes, theory=theory)
    objective = _objective(manipulator, measured, params, model_mode, theory)
    z0 = params.start / params.scale
    _check_identifiable(list(params.keys), objective.jacobian(z0), measured.mode.size)
    sol = optimize.least_squares(
        objective.residual,
        z0,
        jac=objective.jacobian,
        bounds=(params.lower, np.full(z0.size, np.inf)),
        method="trf",
        x_scale="jac",
        xtol=1e-12,
        ftol=1e-12,
        gtol=1e-12,
        max_nfev=200,
    )
    r = objective.residual(sol.x)
    dof = measured.mode.size - len(params.keys)
    conf = _confidence(objective.jacobian(sol.x), r, dof, known_scatter=measured.std_hz is not None)
    f, _ = objective.evaluate(sol.x)
    return Identification(
        manipulator=objective.arm_of(sol.x),
        fitted=_fitted(params, sol.x * params.scale, conf),
        measured=measured,
        model_hz=f,
        residuals_hz=f - measured.frequency_hz,
        sigma=conf.sigma,
        dof=dof,
        message=str(sol.message),
        nfev=int(sol.nfev),
        model_mode=model_mode,
        mac=mac,
        warnings=_scatter_warnings(r, dof, known_scatter=measured.std_hz is not None),
    )


class _Free(NamedTuple):
    """The free parameters of a fit: keys, starting values, scales and lower bounds."""

    keys: tuple[str, ...]
    start: np.ndarray  #: the case's values, in the units of the keys
    scale: np.ndarray  #: each parameter's unit of change (:func:`_scale`)
    lower: np.ndarray  #: 0 for stiffnesses, masses and inertias, -inf for angles (scaled)


def _free_parameters(manipulator: Manipulator, free: Sequence[str]) -> _Free:
    """Check the keys ``free`` (CaseError naming ``--free``) and read their starting values."""
    keys = [k.strip() for k in free]
    if not keys:
        raise CaseError(_COMMAND_LINE, "--free", "no key", "at least one parameter key")
    if len(set(keys)) != len(keys):
        raise CaseError(_COMMAND_LINE, "--free", f"a key given twice in {keys}", "distinct keys")
    values: list[float] = []
    for key in keys:
        try:
            values.append(parameter_value(manipulator, key))
        except ValueError as exc:
            raise CaseError(
                _COMMAND_LINE, "--free", repr(key), str(exc).split(": ", 1)[1]
            ) from None
    start = np.array(values)
    scale = np.array([_scale(manipulator, k, v) for k, v in zip(keys, start, strict=True)])
    bounded = np.array([not k.endswith("angle_deg") for k in keys])
    return _Free(tuple(keys), start, scale, np.where(bounded, 0.0, -np.inf))


class _Objective(NamedTuple):
    """The least-squares problem on the scaled parameters z = p / scale."""

    arm_of: Callable[[np.ndarray], Manipulator]  #: the case with parameters z
    evaluate: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]  #: frequencies, derivatives
    residual: Callable[[np.ndarray], np.ndarray]  #: (f_k - f_meas,k) / s_k
    jacobian: Callable[[np.ndarray], np.ndarray]  #: d residual / d z


def _objective(
    manipulator: Manipulator,
    measured: Measured,
    free: _Free,
    model_mode: np.ndarray,
    theory: Theory,
) -> _Objective:
    """Residuals and Jacobian from the exact frequencies and their exact derivatives, one
    solve a point (the last one cached: least_squares asks for both at the same z)."""
    from analytic.sensitivity import frequency_sensitivities

    keys, scale = list(free.keys), free.scale
    modes = int(model_mode.max())
    # without a stated scatter, the measurements share one relative scatter (estimated later)
    sigma_k = measured.std_hz if measured.std_hz is not None else measured.frequency_hz.copy()
    pick = model_mode - 1
    cache: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}

    def arm_of(z: np.ndarray) -> Manipulator:
        arm = manipulator
        for key, value in zip(keys, z * scale, strict=True):
            arm = with_parameter(arm, key, value)
        return arm

    def evaluate(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        tag = np.asarray(z, float).tobytes()
        if tag not in cache:
            s = frequency_sensitivities(arm_of(z), theory=theory, modes=modes, parameters=keys)
            cache.clear()
            cache[tag] = (s.frequencies_hz[pick], s.derivatives[pick])
        return cache[tag]

    def residual(z: np.ndarray) -> np.ndarray:
        f, _ = evaluate(z)
        return (f - measured.frequency_hz) / sigma_k

    def jacobian(z: np.ndarray) -> np.ndarray:
        _, d = evaluate(z)
        return np.nan_to_num(d) * scale[None, :] / sigma_k[:, None]

    return _Objective(arm_of, evaluate, residual, jacobian)


class _Confidence(NamedTuple):
    sigma: float  #: the scatter the intervals use
    quantile: float  #: z of a two-sided 95 % interval (normal, or Student's t)
    cov: np.ndarray  #: (p, p) covariance of the scaled parameters


def _confidence(j: np.ndarray, r: np.ndarray, dof: int, *, known_scatter: bool) -> _Confidence:
    """sigma^2 (J^T J)^{-1} and the 95 % quantile, docs/FORMULATION.md (Q.8): sigma = 1 with a
    known scatter, else estimated from the residuals (NaN without degrees of freedom)."""
    p = j.shape[1]
    if known_scatter:
        sigma, quantile = 1.0, Z95
    elif dof > 0:
        sigma, quantile = float(np.sqrt(r @ r / dof)), float(stats.t.ppf(0.975, dof))
    else:
        sigma, quantile = math.nan, math.nan
    try:
        cov = np.linalg.inv(j.T @ j) * sigma**2
    except np.linalg.LinAlgError:
        cov = np.full((p, p), math.nan)
    return _Confidence(sigma, quantile, cov)


def _fitted(free: _Free, values: np.ndarray, conf: _Confidence) -> tuple[Fitted, ...]:
    """The fitted values with their standard errors and intervals, in the units of the keys."""
    std = np.sqrt(np.abs(np.diag(conf.cov))) * free.scale
    q = conf.quantile
    return tuple(
        Fitted(
            key=key,
            initial=float(s0),
            value=float(v),
            std=float(e),
            ci95=(float(v - q * e), float(v + q * e)),
        )
        for key, s0, v, e in zip(free.keys, free.start, values, std, strict=True)
    )


def _scatter_warnings(r: np.ndarray, dof: int, *, known_scatter: bool) -> tuple[str, ...]:
    """A warning when the residuals exceed a stated scatter (see :data:`CHI2_WARN`)."""
    chi2 = float(r @ r) / max(dof, 1)
    if not known_scatter or chi2 <= CHI2_WARN:
        return ()
    return (
        f"the fitted residuals exceed the measured scatter (reduced chi-square {chi2:.3g}): "
        "the model with these free parameters does not explain the measurements, and the "
        "intervals, which assume the scatter, are too narrow",
    )


def _check_identifiable(keys: list[str], jac: np.ndarray, measurements: int) -> None:
    """Refuse a parameter the frequencies cannot determine (see :data:`IDENTIFIABLE_RCOND`)."""
    if len(keys) > measurements:
        raise CaseError(
            _COMMAND_LINE,
            "--free",
            f"{len(keys)} parameters ({', '.join(keys)}) for {measurements} measured frequencies",
            "at most as many free parameters as measured frequencies",
        )
    cols = np.linalg.norm(jac, axis=0)
    if not np.all(np.isfinite(jac)) or cols.max() == 0.0:
        raise CaseError(
            _COMMAND_LINE,
            "--free",
            f"{', '.join(keys)}: no effect on the measured frequencies",
            "parameters the measured frequencies depend on",
        )
    _, sv, vt = np.linalg.svd(jac / cols.max())
    if sv[-1] < IDENTIFIABLE_RCOND * sv[0]:
        worst = keys[int(np.argmax(np.abs(vt[-1])))]
        raise CaseError(
            _COMMAND_LINE,
            "--free",
            f"{worst}, which the measured frequencies cannot determine (sensitivity rank "
            f"{int(np.sum(sv >= IDENTIFIABLE_RCOND * sv[0]))} of {len(keys)})",
            "parameters that change the measured frequencies independently",
        )


def updated_case_text(case_path: str | Path, identification: Identification) -> str:
    """The case file's own text with the fitted values written in (comments and layout kept:
    tomlkit), for ``flexmodes identify`` to save."""
    import tomlkit

    from flexmodes.tomlfile import read_toml

    read_toml(case_path, kind="case file")  # the bounded, checked read first
    doc = tomlkit.parse(Path(case_path).read_text(encoding="utf-8"))
    for f in identification.fitted:
        table, rest = f.key.split("[", 1)
        index = int(rest.split("]", 1)[0])
        name = rest.split(".", 1)[1]
        item = doc[table][index]
        item[name] = f.value
        item[name].comment(f"identified: 95 % interval [{f.ci95[0]:.6g}, {f.ci95[1]:.6g}]")
    return tomlkit.dumps(doc)
