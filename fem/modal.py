"""From a manipulator to a :class:`~flexmodes.results.ModalResult` with the beam elements, and
fem's statement of its accuracy.

What fem promises. Every frequency within :data:`PROMISED_RTOL` (1e-6) relative of the exact
solution of the same model, on the default mesh (chosen for the request, :mod:`fem.mesh`) and on
an explicit one alike; where its own estimate of a mode's error exceeds that, it says so with an
:class:`~flexmodes.errors.AccuracyWarning` and in ``Accuracy.warnings``, and above the hard
limits it refuses (:class:`~flexmodes.errors.SolverError`). Each mode carries two indicators:

- ``frequency_error``: the discretisation error from the elements' error law, the larger of
  C (k h)^4 weighted by each link's share of the mode's strain energy (an estimate of the
  mode's own error, :func:`fem.mesh.link_error_terms`) and its largest value over the links
  (which bounds the error of every exact mode up to that frequency, so that none is missed or
  out of order, :func:`fem.mesh.resolution`), plus the rounding floor of the energies
  (:data:`ROUNDING_FLOOR` times machine precision times the largest (L/h)^2), plus the part
  of the frequency's change from the same model on half the elements that the error law
  does not predict (rounding, which grows with the mesh, or a failure of the law). The half
  mesh costs about half a solve more, once: its eigenvalues are kept for the same request
  again (:func:`_coarse_eigenvalues`, a cache of a pure function of the frozen inputs).
- ``backward_error``: ||K phi - lambda M phi||_1 / ((||K||_1 + |lambda| ||M||_1) ||phi||_1)
  of the eigenpair (:class:`fem.spectrum.EigenSolution`); a backward stable solve gives ~1e-16.

Hard limits: a backward error above :data:`BACKWARD_LIMIT` is refused; so is an estimated
frequency error of 1 or more (the error law reaches 1 at k h ~ 6.2, about one element per
wavelength: the mesh cannot represent the mode at all, and the number is not an approximation
of it) on the default mesh. On an explicit mesh such modes are returned with a warning that
says so: convergence studies ask for coarse meshes on purpose (2 elements a link) and the
modes the mesh does resolve are still wanted.
"""

from __future__ import annotations

import functools
import math
import time
import warnings
from collections.abc import Sequence

import numpy as np

from fem.assembly import FemModel, assemble, check_elements
from fem.elements import AXIAL_DOFS, BENDING_DOFS, axial_shapes, bending_shapes, used_dofs
from fem.mesh import MESH_MARGIN, default_mesh, link_error_terms, resolution
from fem.spectrum import DENSE_MAX_DOF, EigenSolution, eigen, eigenvalues
from flexmodes.caching import pure_cache
from flexmodes.errors import AccuracyWarning, SolverError
from flexmodes.model import Manipulator, check_modes, check_theory, stations
from flexmodes.results import Accuracy, ModalResult, make_result

#: The relative frequency accuracy fem promises (see the module docstring).
PROMISED_RTOL = 1e-6

#: Elements a link of the modal models (fem.modal_data), which take an explicit mesh.
DEFAULT_ELEMENTS = 192

#: Backward error fem promises per eigenpair: the solve is backward stable (measured
#: <= 1e-15 on the bundled cases and the random arms of tests/fem/test_fuzz_fem.py); more
#: means an eigen solve that did not converge.
BACKWARD_RTOL = 1e-10

#: Backward error beyond which a pair is refused: no model within 1e-6 of this one (relative
#: to the norms of K and M) has it as an eigenpair.
BACKWARD_LIMIT = 1e-6

#: Estimated frequency error at and beyond which fem refuses (see the module docstring).
ERROR_LIMIT = 1.0

#: The energies of the Rayleigh-Ritz step carry machine precision times (L/h)^2 (see
#: fem.assembly.FemModel.energy_matrix); the frequencies were measured within this many times
#: that on the two-link arm from 1000 to 100000 elements a link (Timoshenko: 2e-5 at 100000).
ROUNDING_FLOOR = 10.0

#: Largest model fem assembles: scipy.sparse's 32-bit indices.
MAX_DOF = 2**31 - 1

_EPS = float(np.finfo(float).eps)


def local_displacements(
    model: FemModel, vectors: np.ndarray, x: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """U and V in each link's frame at abscissae ``x``, interpolated with the shape functions.

    Parameters
    ----------
    model : FemModel
    vectors : ndarray, shape (N, m)
        Global DOF vectors.
    x : ndarray, shape (n, P)
        Abscissae on each link, m, in [0, L_i].

    Returns
    -------
    u, v : ndarray, shape (m, n, P)

    Examples
    --------
    >>> from flexmodes import Joint, Link, Manipulator, Material, Rectangle
    >>> steel = Material(youngs_modulus=210e9, density=7800.0, poisson_ratio=0.3)
    >>> link = Link(length=1.0, material=steel, section=Rectangle(width=0.02, thickness=0.01))
    >>> arm = Manipulator(name="cantilever", links=(link,), joints=(Joint(),))
    >>> import numpy as np
    >>> from fem import assemble, eigen, local_displacements
    >>> model = assemble(arm, theory="euler-bernoulli", elements=4)
    >>> modes = eigen(model, modes=1)
    >>> u, v = local_displacements(model, modes.vectors, np.array([[0.0, 0.5, 1.0]]))
    >>> print(f"{v[0, 0, 1] / v[0, 0, 2]:.4f}")  # mid-span over tip; closed form 0.3395
    0.3395
    """
    x = np.asarray(x, float)
    m = vectors.shape[1]
    u = np.empty((m, *x.shape))
    v = np.empty((m, *x.shape))
    for i, mesh in enumerate(model.links):
        e, nu, nv = _sampling(tuple(x[i].tolist()), mesh.h, mesh.phi, mesh.n_elements, model.axial)
        local = mesh.local_dofs(vectors, elements=e)  # (P, 10, m): the sampled elements only
        u[:, i, :] = np.einsum("pk,pkm->mp", nu, local[:, list(AXIAL_DOFS), :])
        v[:, i, :] = np.einsum("pk,pkm->mp", nv, local[:, list(BENDING_DOFS), :])
    return u, v


@functools.lru_cache(maxsize=256)
def _sampling(
    x: tuple[float, ...], h: float, phi: float, n_elements: int, axial: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The element of each abscissa ``x`` (m) on a link of ``n_elements`` elements of length
    ``h``, and the axial and bending shape functions there, shapes (P,), (P, 3), (P, 7);
    read-only (a pure function of its inputs, cached: the common stations are the same for
    every solve of an arm)."""
    s = np.asarray(x) / h
    e = np.clip(np.floor(s).astype(int), 0, n_elements - 1)
    xi = s - e
    nu, _ = axial_shapes(xi, h, axial)
    nv, _, _, _ = bending_shapes(xi, h, phi)
    for a in (e, nu, nv):
        a.flags.writeable = False
    return e, nu, nv


def axial_energy_fraction(model: FemModel, vectors: np.ndarray) -> np.ndarray:
    """phi^T K_axial phi / phi^T K phi of each mode; NaN where phi^T K phi is 0 (rigid body):
    the axial share docs/FORMULATION.md (S.2).

    Both energies are evaluated in deformation coordinates (:meth:`FemModel.energy_matrix`), so
    the fraction of a bending mode is not polluted by the round-off of the stiff axial terms.

    Parameters
    ----------
    model : FemModel
    vectors : ndarray, shape (N, m)

    Returns
    -------
    ndarray, shape (m,), values in [0, 1] or NaN

    Examples
    --------
    >>> from flexmodes import Joint, Link, Manipulator, Material, Rectangle
    >>> steel = Material(youngs_modulus=210e9, density=7800.0, poisson_ratio=0.3)
    >>> link = Link(length=1.0, material=steel, section=Rectangle(width=0.02, thickness=0.01))
    >>> arm = Manipulator(name="cantilever", links=(link,), joints=(Joint(),))
    >>> from fem import assemble, axial_energy_fraction, eigen
    >>> model = assemble(arm, theory="timoshenko", elements=8)
    >>> share = axial_energy_fraction(model, eigen(model, modes=8).vectors)
    >>> print(" ".join(f"{s:.2f}" for s in share))  # the strip's first axial mode is its 8th
    0.00 0.00 0.00 0.00 0.00 0.00 0.00 1.00
    """
    total, axial = (np.diag(e) for e in model.energy_matrices(vectors, parts=("total", "axial")))
    with np.errstate(invalid="ignore", divide="ignore"):
        share = np.where(total > 0, axial / np.where(total > 0, total, 1.0), np.nan)
    return np.clip(share, 0.0, 1.0)


def n_dof(manipulator: Manipulator, *, theory: str, elements: Sequence[int]) -> int:
    """Number of DOFs :func:`fem.assemble` gives ``manipulator`` with ``elements`` a link."""
    used = used_dofs(theory)
    per_element = int(used[6:].sum()) + (3 if theory != "inextensible" else 2)
    twists = sum(1 for j in manipulator.joints if not j.is_rigid)
    return per_element * int(sum(elements)) + twists


def _request_mesh(
    manipulator: Manipulator, theory: str, modes: int, elements: int | Sequence[int] | None
) -> tuple[int, ...]:
    """The mesh a request solves on (the default one when ``elements`` is None), after
    refusing an unknown theory or a mode count that is not an integer >= 1."""
    check_theory(theory)
    modes = check_modes(modes)
    if elements is None:
        return tuple(default_mesh(manipulator, theory=theory, modes=int(modes), rtol=PROMISED_RTOL))
    return tuple(check_elements(elements, manipulator.n_links))


def memory_estimate(
    manipulator: Manipulator,
    *,
    theory: str,
    modes: int,
    elements: int | Sequence[int] | None = None,
) -> int:
    """Estimated peak memory of :func:`solve` with these arguments, bytes.

    Computed from the mesh (:func:`fem.mesh.default_mesh` when ``elements`` is None) without
    assembling anything: the sparse matrices and their triplets, the banded factor, ARPACK's
    Lanczos and Ritz vectors (2 ncv + m vectors of N, ncv = max(2 m + 1, 20)) or the dense
    path's N x N arrays, the modes and their products with K and M, and the half mesh's solve
    (see the module docstring) beside the fine mesh's modes. Checked against the peak that
    tracemalloc measures (tests/fem/test_memory.py): within :data:`MEMORY_FACTOR` of it.

    Parameters
    ----------
    manipulator : Manipulator
    theory : {"timoshenko", "euler-bernoulli", "inextensible"}
    modes : int
    elements : int or sequence of int, optional
        As for :func:`solve`.

    Returns
    -------
    int
        Bytes.

    Raises
    ------
    ValueError
        For an unknown theory or a bad ``modes`` or ``elements``.

    Examples
    --------
    >>> from flexmodes import Joint, Link, Manipulator, Material, Rectangle
    >>> steel = Material(youngs_modulus=210e9, density=7800.0, poisson_ratio=0.3)
    >>> link = Link(length=1.0, material=steel, section=Rectangle(width=0.02, thickness=0.01))
    >>> arm = Manipulator(name="cantilever", links=(link,), joints=(Joint(),))
    >>> import fem
    >>> for elements in (None, 10**6):  # the default mesh (46 elements), a million
    ...     need = fem.memory_estimate(arm, theory="euler-bernoulli", modes=10, elements=elements)
    ...     print(f"{need:.1e} B")
    2.0e+06 B
    8.1e+09 B
    """
    counts = _request_mesh(manipulator, theory, modes, elements)
    fine = _solve_bytes(manipulator, theory, int(modes), counts)
    half = tuple(max(1, e // 2) for e in counts)
    coarse = _solve_bytes(manipulator, theory, int(modes), half)
    n = n_dof(manipulator, theory=theory, elements=counts)
    # while the half mesh is solved, the fine model and its modes are alive
    kept = _model_bytes(manipulator, theory, counts) + 8 * 4 * n * min(int(modes), n)
    return int(max(fine, kept + coarse))


#: :func:`memory_estimate` against tracemalloc's peak: measured/estimated within
#: [1 / MEMORY_FACTOR, MEMORY_FACTOR] on the requests of tests/fem/test_memory.py (it errs
#: on the high side: 0.5 to 0.8 measured, from 10 modes at the default mesh to 200 modes and
#: 3000 elements a link).
MEMORY_FACTOR = 2.5


#: Seconds a solve takes per degree of freedom and Lanczos vector (ncv = max(2 m + 1, 20)
#: of them), the half mesh's solve included: over twice the 0.3e-6 to 1.25e-6 measured on one
#: core of the 2-core reference machine (python -m benchmarks.memory, reports/memory/).
SECONDS_PER_DOF_VECTOR = 3e-6
#: Seconds of any solve (assembly set-up, result).
BASE_SECONDS = 0.05


def time_estimate(
    manipulator: Manipulator,
    *,
    theory: str,
    modes: int,
    elements: int | Sequence[int] | None = None,
) -> float:
    """Estimated wall time of :func:`solve` with these arguments on one core, seconds.

    From the mesh (:func:`fem.mesh.default_mesh` when ``elements`` is None), without
    assembling anything: the Lanczos iterations' cost, degrees of freedom times Lanczos
    vectors. An order of magnitude for refusing runaway requests before they start, not a
    prediction (upper values of the reference machine's times).

    Parameters
    ----------
    manipulator : Manipulator
    theory : {"timoshenko", "euler-bernoulli", "inextensible"}
    modes : int
    elements : int or sequence of int, optional
        As for :func:`solve`.

    Returns
    -------
    float
        Seconds.

    Examples
    --------
    >>> from flexmodes import Joint, Link, Manipulator, Material, Rectangle
    >>> steel = Material(youngs_modulus=210e9, density=7800.0, poisson_ratio=0.3)
    >>> link = Link(length=1.0, material=steel, section=Rectangle(width=0.02, thickness=0.01))
    >>> arm = Manipulator(name="cantilever", links=(link,), joints=(Joint(),))
    >>> import fem
    >>> for elements in (None, 10**6):  # the default mesh, a million elements
    ...     t = fem.time_estimate(arm, theory="euler-bernoulli", modes=10, elements=elements)
    ...     print(f"{t:.2g} s")
    0.11 s
    2.5e+02 s
    """
    counts = _request_mesh(manipulator, theory, modes, elements)
    n = n_dof(manipulator, theory=theory, elements=counts)
    ncv = max(2 * min(int(modes), n) + 1, 20)
    return BASE_SECONDS + SECONDS_PER_DOF_VECTOR * n * ncv


def _model_bytes(manipulator: Manipulator, theory: str, counts: tuple[int, ...]) -> int:
    """The assembled model: K, K_axial, M_local and the maps, kept as CSR (12 bytes a
    nonzero)."""
    used = int(used_dofs(theory).sum()) - (1 if theory == "inextensible" else 0)
    entries = used * used * int(sum(counts))
    frames = 3 * manipulator.n_links * 4 * manipulator.n_links
    absolute = (used + 1) * int(sum(counts))
    return 12 * (3 * entries + 4 * absolute + frames)


def _solve_bytes(manipulator: Manipulator, theory: str, modes: int, counts: tuple[int, ...]) -> int:
    """Peak bytes of one :func:`_solve_and_estimate` on ``counts``."""
    n = n_dof(manipulator, theory=theory, elements=counts)
    m = min(modes, n)
    used = int(used_dofs(theory).sum()) - (1 if theory == "inextensible" else 0)
    total_elements = int(sum(counts))
    absolute = (used + 1) * total_elements
    model = _model_bytes(manipulator, theory, counts)
    # assembly: the triplets of K, K_axial and M_local (row, col, value) and the summed copies
    assembly = 16 * 3 * used * used * total_elements * 2
    factor = 8 * 2 * 12 * n
    free = n - manipulator.n_pins
    if free <= DENSE_MAX_DOF or m > free // 2:
        eigen_work = 8 * (3 * free * free + 3 * absolute * free)
    else:
        ncv = min(free, max(2 * m + 1, 20))
        eigen_work = 8 * free * (2 * ncv + m)
        if manipulator.n_pins == 0:
            # R W (fem.spectrum._mass_root): ~7 entries a row of 12 bytes, alive through the
            # Lanczos solve (its makings, ~30 entries a row, are freed before it and stay
            # below the assembly's triplets)
            eigen_work += 12 * 8 * absolute
    # modes and their products: x, W x, M x, K x, residuals, element deformations (7 a slot)
    vectors = 8 * m * (3 * n + 2 * absolute + 7 * total_elements)
    shapes = 8 * m * 21 * manipulator.n_links * 2 * 4
    return model + max(assembly, factor + eigen_work + vectors) + shapes


def solve(
    manipulator: Manipulator,
    *,
    theory: str = "timoshenko",
    modes: int = 10,
    elements: int | Sequence[int] | None = None,
) -> ModalResult:
    """Natural frequencies and mode shapes of ``manipulator`` with the project's beam elements.

    Parameters
    ----------
    manipulator : Manipulator
    theory : {"timoshenko", "euler-bernoulli", "inextensible"}
    modes : int
        Number of lowest modes, 1 <= modes <= number of DOFs (rigid-body modes included).
    elements : int or sequence of int, optional
        Elements per link (one number, or one a link), >= 1. None (default): the mesh is
        chosen for the request (:func:`fem.mesh.default_mesh`), finer for higher modes.

    Returns
    -------
    ModalResult
        ``solver="fem"``; frequencies in Hz, ascending, rigid-body modes (one per pin) exactly
        0.0; shapes at the common stations; ``axial_energy_fraction``; ``accuracy`` (see the
        module docstring); ``details`` with ``elements_per_link`` (list), ``mesh``
        (``"default"`` or ``"explicit"``), ``n_dof``, ``eigen_path``, ``shift``, ``residuals``
        (||K phi - omega^2 M phi|| / ||K phi|| per mode), ``condition`` (of the scaled
        stiffness), ``element``.

    Raises
    ------
    ValueError
        For an unknown theory, a bad ``elements`` or ``modes``, or a model beyond
        :data:`MAX_DOF` DOFs; :class:`~flexmodes.errors.OptionError` (a ValueError) for more
        modes than the model has DOFs.
    SolverError
        When the eigen solve fails or a mode is beyond the hard limits (see the module
        docstring).

    Warns
    -----
    AccuracyWarning
        When a mode's estimated frequency error exceeds :data:`PROMISED_RTOL` or its backward
        error :data:`BACKWARD_RTOL`.

    Examples
    --------
    >>> from flexmodes import Joint, Link, Manipulator, Material, Rectangle
    >>> steel = Material(youngs_modulus=210e9, density=7800.0, poisson_ratio=0.3)
    >>> link = Link(length=1.0, material=steel, section=Rectangle(width=0.02, thickness=0.01))
    >>> arm = Manipulator(name="cantilever", links=(link,), joints=(Joint(),))
    >>> import math
    >>> beta_1 = 1.8751040687  # first root of 1 + cos(b) cosh(b) = 0
    >>> f_1 = beta_1**2 / (2 * math.pi * link.length**2) * math.sqrt(link.EI / link.rhoS)
    >>> import fem
    >>> for n in (2, 4, 8):  # the error falls as h^4: 16 times a halving
    ...     f = fem.solve(arm, theory="euler-bernoulli", modes=1, elements=n).frequencies_hz[0]
    ...     print(f"{n} elements: {f / f_1 - 1:.2e}")
    2 elements: 4.83e-04
    4 elements: 3.27e-05
    8 elements: 2.08e-06
    """
    check_theory(theory)
    modes = check_modes(modes)
    explicit = elements is not None
    if explicit:
        counts = check_elements(elements, manipulator.n_links)
    else:
        counts = default_mesh(manipulator, theory=theory, modes=modes, rtol=PROMISED_RTOL)
    _check_size(manipulator, theory, counts, explicit)
    start = time.perf_counter()
    try:
        model, sol, errors = _solve_and_estimate(manipulator, theory, int(modes), counts)
        refined = False
        if not explicit and np.nanmax(errors.frequency, initial=0.0) > PROMISED_RTOL:
            # The a-priori mesh rule fell short (a mode's energy where the rule could not know
            # it): once more, each link refined by what its own error terms ask.
            finer = _refined(manipulator, theory, counts, sol)
            _check_size(manipulator, theory, finer, explicit)
            model, sol, errors = _solve_and_estimate(manipulator, theory, int(modes), finer)
            refined = True
        u, v = local_displacements(model, sol.vectors, stations(manipulator).x)
        fraction = _energy_fraction(model, sol, errors)
    except np.linalg.LinAlgError as exc:
        raise SolverError("fem", f"a factorisation failed ({exc}); try another mesh") from None
    except MemoryError:
        size = n_dof(manipulator, theory=theory, elements=counts)
        raise SolverError("fem", f"out of memory for a model of {size} DOFs") from None
    fraction[sol.eigenvalues == 0.0] = np.nan
    accuracy, issued = _accuracy_statement(sol, errors, explicit=explicit)
    elapsed = time.perf_counter() - start
    details = {
        "elements_per_link": list(model.elements),
        "mesh": "explicit" if explicit else "default",
        "refined": refined,
        "n_dof": model.n_dof,
        "eigen_path": sol.path,
        "shift": sol.shift,
        "residuals": sol.residuals.tolist(),
        "condition": sol.condition,
        "element": (
            "interdependent-interpolation Timoshenko"
            if theory == "timoshenko"
            else "cubic Hermite Euler-Bernoulli"
        )
        + (", axially rigid links" if theory == "inextensible" else ", quadratic axial field"),
    }
    for warning in issued:
        warnings.warn(warning, stacklevel=2)
    return make_result(
        manipulator,
        solver="fem",
        theory=theory,
        frequencies_hz=sol.frequencies_hz,
        u_local=u,
        v_local=v,
        elapsed_s=elapsed,
        axial_energy_fraction=fraction,
        details=details,
        accuracy=accuracy,
    )


def _check_size(
    manipulator: Manipulator, theory: str, counts: tuple[int, ...], explicit: bool
) -> None:
    n = n_dof(manipulator, theory=theory, elements=counts)
    if n > MAX_DOF:
        what = "elements" if explicit else "modes (the mesh they need)"
        raise ValueError(
            f"{what}: the model would have {n} DOFs; fem assembles at most {MAX_DOF} "
            "(32-bit sparse indices)"
        )


class _Errors:
    """The per-mode error indicators of one solve."""

    def __init__(
        self,
        frequency: np.ndarray,
        rounding: np.ndarray,
        law: np.ndarray,
        coarse: bool,
        energies: tuple[np.ndarray, np.ndarray],
    ) -> None:
        self.frequency = frequency  # (m,) the estimate reported
        self.rounding = rounding  # (m,) the part attributed to rounding
        self.law = law  # (m,) the error law's part (the discretisation error)
        self.coarse = coarse  # whether the coarse mesh was solved (rounding regime)
        self.energies = energies  # (n, m) twice each link's strain energy: total, axial


def _energy_fraction(model: FemModel, sol: EigenSolution, errors: _Errors) -> np.ndarray:
    """:func:`axial_energy_fraction` of the modes of ``sol`` from the links' energies the
    error estimate evaluated (:meth:`FemModel.link_energies`) and the springs' (the diagonal
    of :meth:`FemModel.energy_matrices`, without a second pass over the elements)."""
    total, axial = errors.energies
    twist = sol.vectors[model.spring_dofs]
    springs = model.spring_stiffness @ (twist * twist)
    whole = total.sum(axis=0) + springs
    with np.errstate(invalid="ignore", divide="ignore"):
        share = np.where(whole > 0, axial.sum(axis=0) / np.where(whole > 0, whole, 1.0), np.nan)
    return np.clip(share, 0.0, 1.0)


def _solve_and_estimate(
    manipulator: Manipulator, theory: str, modes: int, counts: tuple[int, ...]
) -> tuple[FemModel, EigenSolution, _Errors]:
    model = assemble(manipulator, theory=theory, elements=counts)
    sol = eigen(model, modes=modes)
    return model, sol, _estimate(model, sol)


def _estimate(model: FemModel, sol: EigenSolution) -> _Errors:
    """The error law's estimate of each mode, its rounding floor, and where rounding may
    dominate, the check against the same model on half the elements (see the module
    docstring)."""
    m, r = len(sol.eigenvalues), sol.n_rigid
    lam = sol.eigenvalues
    terms = np.zeros((len(model.links), m))
    floor = ROUNDING_FLOOR * _EPS * max(e * e for e in model.elements)
    frequency = np.zeros(m)
    rounding = np.zeros(m)
    law = np.zeros(m)
    energies = (np.zeros((len(model.links), m)), np.zeros((len(model.links), m)))
    if m > r:
        total, axial = model.link_energies(sol.vectors[:, r:])
        energies[0][:, r:], energies[1][:, r:] = total, axial
        terms[:, r:] = link_error_terms(
            model.manipulator,
            theory=model.theory,
            elements=model.elements,
            omega=np.sqrt(lam[r:]),
            bending_energy=(total - axial) / lam[None, r:],
            axial_energy=axial / lam[None, r:],
        )
        bound = resolution(
            model.manipulator, theory=model.theory, elements=model.elements, omega=np.sqrt(lam[r:])
        )
        law[r:] = np.maximum(terms[:, r:].sum(axis=0), bound.max(axis=0))
        frequency[r:] = law[r:] + floor
        rounding[r:] = floor
    coarse = False
    if m > r and max(model.elements) > 1:
        # The frequency's change from half the elements, less the change the error law
        # predicts (its terms grow as (E / E_half)^4): what remains is rounding (mostly the
        # fine mesh's, which grows with the mesh) or a failure of the law.
        coarse = True
        half = tuple(max(1, e // 2) for e in model.elements)
        lam_small = _coarse_eigenvalues(model.manipulator, model.theory, half, model.axial, m)
        have = len(lam_small)
        unexplained = np.full(m, np.nan)
        if have > r:
            growth = (np.array(model.elements) / np.array(half)) ** 4 - 1.0
            predicted = growth @ terms[:, r:have]
            change = np.sqrt(lam_small[r:have] / lam[r:have]) - 1.0
            unexplained[r:have] = np.abs(change - predicted)
        rounding[r:] = np.fmax(rounding[r:], unexplained[r:])
        frequency[r:] = np.where(np.isnan(unexplained[r:]), np.nan, frequency[r:] + unexplained[r:])
    return _Errors(
        frequency=frequency, rounding=rounding, law=law, coarse=coarse, energies=energies
    )


#: Up to this many comparison meshes are kept (a few floats each).
COARSE_CACHE_SIZE = 64


@pure_cache(maxsize=COARSE_CACHE_SIZE)
def _coarse_eigenvalues(
    manipulator: Manipulator, theory: str, elements: tuple[int, ...], axial: str, modes: int
) -> np.ndarray:
    """The lowest min(modes, N) eigenvalues of the model on the comparison mesh ``elements``
    (:func:`_estimate`), read-only; the same request again is answered from a cache (a pure
    function of its frozen inputs: a solve repeated, or the same arm in several studies,
    pays for the comparison mesh once)."""
    small = assemble(manipulator, theory=theory, elements=elements, axial=axial)
    have = min(modes, small.n_dof)
    lam = eigenvalues(small, modes=have)
    lam.flags.writeable = False
    return lam


def _refined(
    manipulator: Manipulator, theory: str, counts: tuple[int, ...], sol: EigenSolution
) -> tuple[int, ...]:
    """Each link's elements grown so that the error law's bound at the highest mode falls to
    PROMISED_RTOL / MESH_MARGIN on it (the bound scales as h^4)."""
    omega = np.sqrt(sol.eigenvalues[-1:])
    bound = resolution(manipulator, theory=theory, elements=counts, omega=omega)[:, 0]
    factor = np.maximum(1.0, (bound * MESH_MARGIN / PROMISED_RTOL) ** 0.25)
    return tuple(max(c, math.ceil(c * f)) for c, f in zip(counts, factor, strict=True))


def _accuracy_statement(
    sol: EigenSolution, errors: _Errors, *, explicit: bool
) -> tuple[Accuracy, list[AccuracyWarning]]:
    """fem's Accuracy for one solve and the warnings it issues; SolverError beyond the hard
    limits."""
    fe, be = errors.frequency, sol.backward_errors
    numbers = np.arange(1, len(fe) + 1)
    unrepresented = fe >= ERROR_LIMIT  # NaN compares False
    beyond = (be > BACKWARD_LIMIT) | (unrepresented & (not explicit))
    if np.any(beyond):
        first = int(np.argmax(beyond))
        if be[first] > BACKWARD_LIMIT:
            why = f"its backward error {be[first]:.1e} exceeds {BACKWARD_LIMIT:g}"
        else:
            why = (
                f"its estimated frequency error {fe[first]:.1e} reaches {ERROR_LIMIT:g}: the "
                "mesh cannot represent it"
            )
        raise SolverError(
            "fem",
            f"{why}; use more elements, fewer modes, or the exact solver (--solver analytic)",
            mode=first + 1,
        )
    issued: list[AccuracyWarning] = []

    def warn(where: np.ndarray, reason: str) -> None:
        issued.append(AccuracyWarning("fem", reason, tuple(numbers[where].tolist())))

    unknown = np.isnan(fe)
    if np.any(unknown):
        warn(
            unknown,
            "no error estimate (the coarser comparison mesh has too few DOFs); use more "
            "elements or the exact solver (--solver analytic)",
        )
    if np.any(unrepresented):
        warn(
            unrepresented,
            f"estimated frequency error up to {float(fe[unrepresented].max()):.1e} reaches "
            f"{ERROR_LIMIT:g}: the mesh cannot represent these modes and their frequencies "
            "are no approximation of them; use more elements (or the default mesh) or the "
            "exact solver (--solver analytic)",
        )
    over = ~unknown & ~unrepresented & (fe > PROMISED_RTOL)
    if np.any(over):
        worst = float(np.nanmax(fe[over]))
        # rounding only where the mesh itself resolves the modes (at 2 elements a link the
        # half mesh's change is unexplained because the law fails at 1, not by rounding)
        by_rounding = (
            errors.coarse
            and np.all(errors.law[over] <= PROMISED_RTOL)
            and np.all(errors.rounding[over] >= 0.5 * fe[over])
        )
        if by_rounding:
            advice = (
                "finer meshes lose accuracy to rounding here; use fewer elements (the default "
                "mesh) or the exact solver (--solver analytic)"
            )
        elif explicit:
            advice = (
                "the mesh is too coarse for these modes; use more elements (or the default "
                "mesh) or the exact solver (--solver analytic)"
            )
        else:
            advice = "use more elements or the exact solver (--solver analytic)"
        warn(
            over,
            f"estimated frequency error up to {worst:.1e} exceeds the promised "
            f"{PROMISED_RTOL:g}; {advice}",
        )
    loose = be > BACKWARD_RTOL
    if np.any(loose):
        warn(
            loose,
            f"backward error up to {float(be[loose].max()):.1e} exceeds {BACKWARD_RTOL:g} (the "
            "eigen solve did not converge well); use the exact solver (--solver analytic)",
        )
    accuracy = Accuracy(
        promised=PROMISED_RTOL,
        frequency_error=fe,
        backward_error=be,
        warnings=tuple(str(w) for w in issued),
    )
    return accuracy, issued
