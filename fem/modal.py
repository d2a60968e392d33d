"""From a manipulator to a :class:`~flexmodes.results.ModalResult` with the beam elements."""

from __future__ import annotations

import time

import numpy as np

from fem.assembly import FemModel, assemble, check_elements
from fem.elements import AXIAL_DOFS, BENDING_DOFS, axial_shapes, bending_shapes
from fem.spectrum import eigen
from flexmodes.model import Manipulator, check_theory, stations
from flexmodes.results import ModalResult, make_result

#: Elements per link of :func:`solve`. The first 10 frequencies of every bundled case
#: (cases/*.toml; all three theories; the file's posture and theta_2..theta_n = 0, 45, 90 deg
#: for the multi-link cases) are then within 1e-6 relative of the value Richardson-extrapolated
#: from 2x and 4x this mesh; see tests/fem/test_default_mesh.py.
DEFAULT_ELEMENTS = 192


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
        s = x[i] / mesh.h
        e = np.clip(np.floor(s).astype(int), 0, mesh.n_elements - 1)
        xi = s - e
        local = mesh.local_dofs(vectors, elements=e)  # (P, 10, m): the sampled elements only
        nu, _ = axial_shapes(xi, mesh.h, model.axial)
        nv, _, _, _ = bending_shapes(xi, mesh.h, mesh.phi)
        u[:, i, :] = np.einsum("pk,pkm->mp", nu, local[:, list(AXIAL_DOFS), :])
        v[:, i, :] = np.einsum("pk,pkm->mp", nv, local[:, list(BENDING_DOFS), :])
    return u, v


def axial_energy_fraction(model: FemModel, vectors: np.ndarray) -> np.ndarray:
    """phi^T K_axial phi / phi^T K phi of each mode; NaN where phi^T K phi is 0 (rigid body).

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


def solve(
    manipulator: Manipulator,
    *,
    theory: str = "timoshenko",
    modes: int = 10,
    elements: int = DEFAULT_ELEMENTS,
) -> ModalResult:
    """Natural frequencies and mode shapes of ``manipulator`` with the project's beam elements.

    Parameters
    ----------
    manipulator : Manipulator
    theory : {"timoshenko", "euler-bernoulli", "inextensible"}
    modes : int
        Number of lowest modes, 1 <= modes <= number of DOFs.
    elements : int
        Elements per link, >= 1.

    Returns
    -------
    ModalResult
        ``solver="fem"``; frequencies in Hz, ascending, rigid-body modes (one per pin) exactly
        0.0; shapes at the common stations; ``axial_energy_fraction``; ``details`` with
        ``elements_per_link``, ``n_dof``, ``eigen_path``, ``shift`` (sigma, rad^2/s^2),
        ``residuals`` (||K phi - omega^2 M phi|| / ||K phi|| per mode), ``element``.

    Raises
    ------
    ValueError
        For an unknown theory, ``elements`` < 1 or ``modes`` outside 1..N.
    SolverError
        When the eigen solve fails.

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
    check_elements(elements)
    start = time.perf_counter()
    model = assemble(manipulator, theory=theory, elements=elements)
    sol = eigen(model, modes=modes)
    u, v = local_displacements(model, sol.vectors, stations(manipulator).x)
    fraction = axial_energy_fraction(model, sol.vectors)
    fraction[sol.eigenvalues == 0.0] = np.nan
    elapsed = time.perf_counter() - start
    details = {
        "elements_per_link": model.elements,
        "n_dof": model.n_dof,
        "eigen_path": sol.path,
        "shift": sol.shift,
        "residuals": sol.residuals.tolist(),
        "element": (
            "interdependent-interpolation Timoshenko"
            if theory == "timoshenko"
            else "cubic Hermite Euler-Bernoulli"
        )
        + (", axially rigid links" if theory == "inextensible" else ", quadratic axial field"),
    }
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
    )
