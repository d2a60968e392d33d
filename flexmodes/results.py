"""The one result type every solver returns, and its JSON document.

A :class:`ModalResult` holds the natural frequencies (Hz, ascending, repeated roots repeated)
and the mode shapes sampled at the common stations (:func:`flexmodes.model.stations`) as
global displacements, plus what produced them. Comparing two solvers is a function of two
results and nothing else.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np

from flexmodes.model import THEORIES, Manipulator, stations

SCHEMA = "flexmodes.result/1"
#: The document with complete modes (the ``modal`` object, docs/CASE_FORMAT.md): /1's fields
#: unchanged plus ``modal``; documents without it stay /1.
SCHEMA_V2 = "flexmodes.result/2"
SCHEMAS: tuple[str, ...] = (SCHEMA, SCHEMA_V2)
SOLVERS: tuple[str, ...] = ("analytic", "fem", "exudyn")


@dataclass(frozen=True)
class Accuracy:
    """What a solver states about the accuracy of each frequency it returns.

    Every solver fills one: the exact solver from its root brackets and the conditioning of
    its determinant, the discretisations from their eigen residuals and discretisation error
    estimates. A solver whose estimate exceeds what it promises says so here (``warnings``)
    and with a :class:`~flexmodes.errors.AccuracyWarning`; it never returns silently wrong.

    Attributes
    ----------
    promised : float
        The relative frequency accuracy the solver promises for this request (e.g. 1e-6 for
        fem at its default mesh), dimensionless.
    frequency_error : ndarray, shape (m,)
        Estimated relative error |f - f_exact| / f_exact of each frequency (absolute error
        over the first elastic frequency for a rigid-body mode); NaN where nothing is known.
    backward_error : ndarray, shape (m,), optional
        Normwise backward error of each eigenpair of a discretisation,
        ||K phi - lambda M phi|| / ((||K|| + |lambda| ||M||) ||phi||); None for the exact
        solver.
    warnings : tuple of str
        One line per broken promise, naming the mode, the estimate and what to do.
    """

    promised: float
    frequency_error: np.ndarray
    backward_error: np.ndarray | None = None
    warnings: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        fe = np.array(self.frequency_error, dtype=float).reshape(-1)
        fe.setflags(write=False)
        object.__setattr__(self, "frequency_error", fe)
        if self.backward_error is not None:
            be = np.array(self.backward_error, dtype=float).reshape(fe.shape)
            be.setflags(write=False)
            object.__setattr__(self, "backward_error", be)
        object.__setattr__(self, "promised", float(self.promised))
        object.__setattr__(self, "warnings", tuple(str(w) for w in self.warnings))

    @property
    def met(self) -> bool:
        """True when no frequency's estimated error exceeds :attr:`promised`."""
        fe = self.frequency_error
        return not bool(np.any(fe[np.isfinite(fe)] > self.promised)) and not self.warnings

    def to_dict(self) -> dict[str, Any]:
        """The ``accuracy`` object of the JSON document."""
        return {
            "promised_rtol": self.promised,
            "frequency_error": _jsonable(self.frequency_error),
            "backward_error": (
                None if self.backward_error is None else _jsonable(self.backward_error)
            ),
            "met": self.met,
            "warnings": list(self.warnings),
        }

    @classmethod
    def from_dict(cls, doc: Mapping[str, Any]) -> Accuracy:
        """Rebuild from :meth:`to_dict` output (JSON nulls become NaN)."""

        def floats(v: Any) -> np.ndarray:
            return np.array([math.nan if x is None else x for x in v], dtype=float)

        be = doc.get("backward_error")
        return cls(
            promised=float(doc["promised_rtol"]),
            frequency_error=floats(doc["frequency_error"]),
            backward_error=None if be is None else floats(be),
            warnings=tuple(doc.get("warnings", ())),
        )


def shape_scale(shapes: np.ndarray) -> np.ndarray:
    """The factor :func:`normalise_shapes` multiplies each mode by, shape (m,).

    Its magnitude makes the largest displacement magnitude 1; its sign makes the component
    of largest absolute value of the flattened mode positive (the sign convention of every
    mode flexmodes reports, mass-normalised ones included).

    Parameters
    ----------
    shapes : ndarray, shape (m, P, 2)
    """
    shapes = np.asarray(shapes, dtype=float)
    if shapes.size == 0:
        return np.ones(shapes.shape[0])
    mag = np.linalg.norm(shapes, axis=-1).max(axis=-1)
    flat = shapes.reshape(shapes.shape[0], -1)
    idx = np.abs(flat).argmax(axis=1)
    sign = np.sign(flat[np.arange(flat.shape[0]), idx])
    sign[sign == 0] = 1.0
    scale = np.where(mag > 0, 1.0 / np.where(mag > 0, mag, 1.0), 1.0)
    # already normalised shapes stay bit-identical (JSON round trips, repeated normalisation)
    scale = np.where(np.abs(scale - 1.0) <= 8 * np.finfo(float).eps, 1.0, scale)
    return sign * scale


def normalise_shapes(shapes: np.ndarray) -> np.ndarray:
    """Scale each mode so that its largest displacement magnitude is 1.

    The sign is fixed too (the component of largest absolute value of the flattened mode is
    made positive), so that results are reproducible across solvers and runs.

    Parameters
    ----------
    shapes : ndarray, shape (m, P, 2)

    Returns
    -------
    ndarray, shape (m, P, 2)
    """
    shapes = np.asarray(shapes, dtype=float)
    if shapes.size == 0:
        return shapes.copy()
    return shapes * shape_scale(shapes)[:, None, None]


@dataclass(frozen=True)
class ModalResult:
    """Natural frequencies and mode shapes of one manipulator, from one solver.

    Attributes
    ----------
    case : str
        The manipulator's name.
    solver : str
        ``"analytic"``, ``"fem"`` or ``"exudyn"``.
    theory : str
        One of :data:`flexmodes.model.THEORIES`.
    angles_deg : tuple of float
        (theta_1, ..., theta_n), degrees.
    frequencies_hz : ndarray, shape (m,)
        Natural frequencies, Hz, ascending; a rigid-body mode is exactly 0.0.
    points : ndarray, shape (P, 2)
        Undeformed global positions of the stations, m (P = 21 n).
    link : ndarray of int, shape (P,)
        1-based link of each station.
    shapes : ndarray, shape (m, P, 2)
        Global displacement of every station in every mode, normalised so that the largest
        displacement magnitude of each mode is 1 (see :func:`normalise_shapes`).
    elapsed_s : float
        Wall time of the solve, s.
    axial_energy_fraction : ndarray, shape (m,), optional
        Share of each mode's strain energy that is axial (0 for a pure bending mode); NaN for
        a rigid-body mode.
    details : Mapping
        Solver-specific metadata (method, mesh, residuals, multiplicities, ...), JSON-able.
    accuracy : Accuracy, optional
        The solver's statement of each frequency's accuracy (see :class:`Accuracy`).
    """

    case: str
    solver: str
    theory: str
    angles_deg: tuple[float, ...]
    frequencies_hz: np.ndarray
    points: np.ndarray
    link: np.ndarray
    shapes: np.ndarray
    elapsed_s: float = 0.0
    axial_energy_fraction: np.ndarray | None = None
    details: Mapping[str, Any] = field(default_factory=dict)
    accuracy: Accuracy | None = None

    def __post_init__(self) -> None:
        if self.solver not in SOLVERS:
            raise ValueError(f"solver must be one of {SOLVERS}, got {self.solver!r}")
        if self.theory not in THEORIES:
            raise ValueError(f"theory must be one of {THEORIES}, got {self.theory!r}")
        f = np.array(self.frequencies_hz, dtype=float)
        pts = np.array(self.points, dtype=float)
        lk = np.array(self.link, dtype=int)
        sh = normalise_shapes(np.array(self.shapes, dtype=float).reshape(len(f), len(pts), 2))
        if pts.shape != (len(lk), 2):
            raise ValueError(f"points must have shape (P, 2) with P = len(link); got {pts.shape}")
        if np.any(np.diff(f) < 0):
            raise ValueError("frequencies_hz must be in ascending order")
        for arr in (f, pts, lk, sh):
            arr.setflags(write=False)
        object.__setattr__(self, "frequencies_hz", f)
        object.__setattr__(self, "points", pts)
        object.__setattr__(self, "link", lk)
        object.__setattr__(self, "shapes", sh)
        object.__setattr__(self, "angles_deg", tuple(float(a) for a in self.angles_deg))
        if self.axial_energy_fraction is not None:
            a = np.array(self.axial_energy_fraction, dtype=float).reshape(len(f))
            a.setflags(write=False)
            object.__setattr__(self, "axial_energy_fraction", a)
        object.__setattr__(self, "details", MappingProxyType(dict(self.details)))
        if self.accuracy is not None and len(self.accuracy.frequency_error) != len(f):
            raise ValueError(
                f"accuracy.frequency_error must have one entry per mode ({len(f)}); got "
                f"{len(self.accuracy.frequency_error)}"
            )

    def __reduce__(self):
        # the read-only details proxy does not pickle; rebuild from plain fields (process pools)
        fields = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        fields["details"] = dict(self.details)
        return (_rebuild, (fields,))

    @property
    def n_modes(self) -> int:
        """Number of modes m."""
        return len(self.frequencies_hz)

    @property
    def omega(self) -> np.ndarray:
        """Circular frequencies, rad/s, shape (m,)."""
        return 2.0 * math.pi * self.frequencies_hz

    def to_dict(
        self, *, include_shapes: bool = False, modal: Mapping[str, Any] | None = None
    ) -> dict[str, Any]:
        """The JSON document of the ``solve`` contract (schema ``flexmodes.result/1``).

        Parameters
        ----------
        include_shapes : bool
            Add the ``modes`` list (stations, displacements, links) as ``--shapes`` does.
        modal : Mapping, optional
            The complete modes (:meth:`flexmodes.modal.ModalData.to_dict`): the document is
            then ``flexmodes.result/2``, the /1 fields unchanged plus ``modal``.
        """
        doc: dict[str, Any] = {
            "schema": SCHEMA if modal is None else SCHEMA_V2,
            "case": self.case,
            "solver": self.solver,
            "theory": self.theory,
            "angles_deg": list(self.angles_deg),
            "frequencies_hz": [float(v) for v in self.frequencies_hz],
        }
        if include_shapes:
            pts = self.points.tolist()
            links = [int(v) for v in self.link]
            doc["modes"] = [
                {
                    "frequency_hz": float(f),
                    "points": pts,
                    "displacement": shape.tolist(),
                    "link": links,
                }
                for f, shape in zip(self.frequencies_hz, self.shapes, strict=True)
            ]
        doc["elapsed_s"] = float(self.elapsed_s)
        if self.accuracy is not None:
            doc["accuracy"] = self.accuracy.to_dict()
        doc["details"] = _jsonable(dict(self.details))
        if modal is not None:
            doc["modal"] = _jsonable(dict(modal))
        return doc

    @classmethod
    def from_dict(cls, doc: Mapping[str, Any]) -> ModalResult:
        """Rebuild a result from :meth:`to_dict` output (shapes need ``include_shapes``), of
        schema /1 or /2 (a /2 document's ``modal`` object is read by
        :func:`flexmodes.modal.modal_from_dict`)."""
        if doc.get("schema") not in SCHEMAS:
            raise ValueError(f"schema must be one of {SCHEMAS}, got {doc.get('schema')!r}")
        f = np.array(doc["frequencies_hz"], dtype=float)
        modes = doc.get("modes")
        if not modes:
            raise ValueError("the document has no 'modes' (write it with include_shapes=True)")
        return cls(
            case=doc["case"],
            solver=doc["solver"],
            theory=doc["theory"],
            angles_deg=tuple(doc["angles_deg"]),
            frequencies_hz=f,
            points=np.array(modes[0]["points"], dtype=float),
            link=np.array(modes[0]["link"], dtype=int),
            shapes=np.array([m["displacement"] for m in modes], dtype=float),
            elapsed_s=float(doc.get("elapsed_s", 0.0)),
            details=doc.get("details", {}),
            accuracy=Accuracy.from_dict(doc["accuracy"]) if doc.get("accuracy") else None,
        )


def _rebuild(fields: dict[str, Any]) -> ModalResult:
    return ModalResult(**fields)


def _jsonable(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.floating | float):
        v = float(value)
        return v if math.isfinite(v) else None
    return value


def make_result(
    manipulator: Manipulator,
    *,
    solver: str,
    theory: str,
    frequencies_hz: np.ndarray,
    u_local: np.ndarray,
    v_local: np.ndarray,
    elapsed_s: float,
    axial_energy_fraction: np.ndarray | None = None,
    details: Mapping[str, Any] | None = None,
    accuracy: Accuracy | None = None,
) -> ModalResult:
    """Build a :class:`ModalResult` from local displacements at the common stations.

    Parameters
    ----------
    manipulator : Manipulator
    solver, theory : str
    frequencies_hz : ndarray, shape (m,)
    u_local, v_local : ndarray, shape (m, n, STATIONS_PER_LINK)
        Axial and transverse displacement of each link at :func:`flexmodes.model.stations`,
        in the link's own frame.
    elapsed_s : float
    axial_energy_fraction : ndarray, shape (m,), optional
    details : Mapping, optional
    accuracy : Accuracy, optional

    Examples
    --------
    >>> from flexmodes import Joint, Link, Manipulator, Material, Rectangle
    >>> steel = Material(youngs_modulus=210e9, density=7800.0, poisson_ratio=0.3)
    >>> link = Link(length=1.0, material=steel, section=Rectangle(width=0.02, thickness=0.01))
    >>> arm = Manipulator(name="cantilever", links=(link,), joints=(Joint(),))

    A result built by hand: the first Euler-Bernoulli mode shape of the strip, sampled at the
    stations (what a solver does with its own shapes):

    >>> import numpy as np
    >>> from flexmodes import make_result, stations
    >>> x = stations(arm).x / link.length  # (1, 21)
    >>> b = 1.8751040687
    >>> s = (np.cosh(b) + np.cos(b)) / (np.sinh(b) + np.sin(b))
    >>> v = np.cosh(b * x) - np.cos(b * x) - s * (np.sinh(b * x) - np.sin(b * x))
    >>> result = make_result(
    ...     arm, solver="analytic", theory="euler-bernoulli", frequencies_hz=[8.3819],
    ...     u_local=np.zeros((1, 1, 21)), v_local=v[None], elapsed_s=0.0,
    ... )
    >>> result.shapes.shape, float(np.abs(result.shapes).max())  # normalised: largest 1
    ((1, 21, 2), 1.0)
    """
    st = stations(manipulator)
    shapes = st.to_global(np.asarray(u_local, float), np.asarray(v_local, float))
    return ModalResult(
        case=manipulator.name,
        solver=solver,
        theory=theory,
        angles_deg=manipulator.angles_deg,
        frequencies_hz=np.asarray(frequencies_hz, float),
        points=st.points,
        link=st.link,
        shapes=shapes,
        elapsed_s=elapsed_s,
        axial_energy_fraction=axial_energy_fraction,
        details=details or {},
        accuracy=accuracy,
    )
