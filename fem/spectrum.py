"""The generalised eigenproblem K phi = omega^2 M phi of an assembled model.

Small models go to the dense ``scipy.linalg.eigh`` (on the shifted and inverted pencil), larger
ones to ``scipy.sparse.linalg.eigsh`` in shift-invert mode.

The shift. K is only semi-definite when a joint is a pin (k_T = 0), so the shift must not be 0.
It is sigma = -lambda_ref, where lambda_ref is the lowest elastic eigenvalue of the same
manipulator meshed with :data:`COARSE_ELEMENTS` elements a link (a dense solve of a few dozen
DOFs, on the inverted pencil: see :func:`reference_eigenvalue` for why not on (K, M)).
Negative, it keeps K - sigma M positive definite whatever the pins, so the factorisation never
meets a singular matrix; of the order of the wanted eigenvalues (the coarse mesh gives an upper
estimate of the fine one's), it keeps the transformed eigenvalues 1 / (lambda - sigma) of
the wanted modes well apart from the rest, so the Lanczos iteration converges in few steps.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import scipy.linalg
import scipy.sparse.linalg as spla

from fem.assembly import FemModel, assemble
from flexmodes.errors import SolverError
from flexmodes.model import Manipulator

#: Models of at most this many DOFs are solved densely (faster than ARPACK at that size). For
#: 10 modes of the three-link arm the dense solve costs more than the sparse one from about
#: 200 DOFs on (benchmarks/: 252 DOFs 14 ms dense, 12 ms sparse; 336 DOFs 21 ms and 8 ms; one
#: or two BLAS threads alike); 256 keeps the two-link arm at 16 elements a link dense.
DENSE_MAX_DOF = 256

#: Elements a link of the coarse model that sets the shift.
COARSE_ELEMENTS = 2

#: A rigid-body eigenvalue must be below this fraction of lambda_ref to be taken as 0: after the
#: shift and inversion the computed zero eigenvalues are round-off (~1e-12 lambda_ref or less),
#: while an elastic one is of the order of lambda_ref or larger.
RIGID_TOL = 1e-6

EIGEN_PATHS: tuple[str, ...] = ("auto", "dense", "sparse")


@dataclass(frozen=True, eq=False)
class EigenSolution:
    """Lowest eigenpairs of a model.

    Attributes
    ----------
    eigenvalues : ndarray, shape (m,)
        omega^2, rad^2/s^2, ascending; rigid-body modes exactly 0.0.
    vectors : ndarray, shape (N, m)
        Mass-normalised modes (phi^T M phi = 1).
    residuals : ndarray, shape (m,)
        ||K phi - omega^2 M phi|| / ||K phi||, with K phi from element forces
        (:meth:`FemModel.stiffness_action`); for a rigid-body mode ||K phi|| /
        (lambda_ref ||M phi||).
    path : str
        ``"dense"`` or ``"sparse"``.
    shift : float
        sigma of the shift-invert solve, rad^2/s^2 (both paths shift and invert).
    reference : float
        lambda_ref, rad^2/s^2 (see the module docstring).
    """

    eigenvalues: np.ndarray
    vectors: np.ndarray
    residuals: np.ndarray
    path: str
    shift: float
    reference: float

    @property
    def frequencies_hz(self) -> np.ndarray:
        """omega / (2 pi), Hz, shape (m,)."""
        return np.sqrt(self.eigenvalues) / (2.0 * np.pi)


def check_modes(model: FemModel, modes: int) -> int:
    """Return ``modes`` if it is an integer in 1..N, else raise ``ValueError``."""
    if isinstance(modes, bool) or not isinstance(modes, int | np.integer) or modes < 1:
        raise ValueError(f"modes must be an integer >= 1; got {modes!r}")
    if modes > model.n_dof:
        raise ValueError(
            f"modes must be at most {model.n_dof}, the number of DOFs of the model at "
            f"elements={model.elements}; got {modes} (use more elements)"
        )
    return int(modes)


def reference_eigenvalue(model: FemModel) -> float:
    """lambda_ref: the lowest elastic eigenvalue of the coarse model, rad^2/s^2.

    Computed on the inverted pencil M x = mu (K + s M) x, mu = 1 / (lambda + s), as the dense
    path of :func:`eigen` is: the direct pencil (K, M) has absolute eigenvalue errors of machine
    precision times its largest eigenvalue, and a stiff joint spring on a rotation carrying
    only the tiny rotary inertia of an element end (k_T / (rho I h) ~ 1e20 (rad/s)^2 for
    k_T = 1e11 N m/rad) buries the wanted ones, ~1 (rad/s)^2, in that noise (it gave a
    negative lambda_ref, hence a shift above the lowest modes). s = 0 without pins (K is then
    positive definite); with pins, s is the lowest eigenvalue of the coarse model with its
    pins made rigid, which is positive, and by interlacing (r pins are r constraints less)
    at most the pinned model's lowest elastic one, so K + s M is well conditioned on the
    rigid-body modes and the wanted eigenvalue keeps its digits.
    """
    manipulator = model.manipulator
    s = 0.0
    if model.n_rigid:
        joints = tuple(replace(j, stiffness=None) if j.is_pin else j for j in manipulator.joints)
        rigid = replace(manipulator, joints=joints)
        s = _coarse_eigenvalue(rigid, model, shift=0.0, index=0)
    return _coarse_eigenvalue(manipulator, model, shift=s, index=model.n_rigid)


def _coarse_eigenvalue(
    manipulator: Manipulator, model: FemModel, *, shift: float, index: int
) -> float:
    """Eigenvalue ``index`` (0-based, ascending) of ``manipulator`` at COARSE_ELEMENTS a link,
    from the inverted pencil M x = mu (K + shift M) x (rad^2/s^2)."""
    coarse = assemble(manipulator, theory=model.theory, elements=COARSE_ELEMENTS, axial=model.axial)
    n = coarse.n_dof
    index = min(index, n - 1)
    md = coarse.mass.toarray()
    mu = scipy.linalg.eigh(
        md,
        coarse.stiffness.toarray() + shift * md,
        eigvals_only=True,
        subset_by_index=[n - 1 - index, n - 1],
    )
    return float(1.0 / mu[0] - shift)


def eigen(
    model: FemModel, *, modes: int, path: str = "auto", maxiter: int | None = None
) -> EigenSolution:
    """The ``modes`` lowest eigenpairs of ``model``.

    Parameters
    ----------
    model : FemModel
    modes : int
        How many, 1 <= modes <= N.
    path : {"auto", "dense", "sparse"}
        ``"auto"`` is dense for at most :data:`DENSE_MAX_DOF` DOFs or when more than half of
        the spectrum is asked for, else sparse.
    maxiter : int, optional
        ARPACK iteration limit (sparse path); None is ARPACK's default.

    Returns
    -------
    EigenSolution

    Raises
    ------
    ValueError
        For a bad ``modes`` or ``path``.
    SolverError
        When ARPACK does not converge, the factorisation fails, or the rigid-body modes are not
        the ones expected (one per pin).

    Examples
    --------
    >>> from flexmodes import Joint, Link, Manipulator, Material, Rectangle
    >>> steel = Material(youngs_modulus=210e9, density=7800.0, poisson_ratio=0.3)
    >>> link = Link(length=1.0, material=steel, section=Rectangle(width=0.02, thickness=0.01))
    >>> arm = Manipulator(name="cantilever", links=(link,), joints=(Joint(),))
    >>> import numpy as np
    >>> from fem import assemble, eigen
    >>> model = assemble(arm, theory="euler-bernoulli", elements=16)
    >>> sol = eigen(model, modes=2)
    >>> print(np.round(np.sqrt(sol.eigenvalues) / (2 * np.pi), 4))  # Hz; exact 8.3819, 52.5285
    [ 8.3819 52.5288]
    >>> phi = sol.vectors
    >>> bool(np.allclose(phi.T @ (model.mass @ phi), np.eye(2)))  # mass-normalised
    True
    """
    m = check_modes(model, modes)
    if path not in EIGEN_PATHS:
        raise ValueError(f"path must be one of {', '.join(EIGEN_PATHS)}; got {path!r}")
    n = model.n_dof
    if path == "auto":
        path = "dense" if (n <= DENSE_MAX_DOF or m > n // 2) else "sparse"
    if path == "sparse" and m >= n - 1:
        raise ValueError(f"the sparse path needs modes < N - 1 = {n - 1}; got {m}")
    lam_ref = reference_eigenvalue(model)
    k, mm = model.stiffness, model.mass
    shift = -lam_ref
    if path == "dense":
        # The inverted pencil M x = mu (K - sigma M) x, mu = 1 / (lambda - sigma): its largest mu
        # are the wanted modes, computed to a relative accuracy that the direct pencil (K, M)
        # loses when the axial stiffness dwarfs the bending one.
        md = mm.toarray()
        mu, vec = scipy.linalg.eigh(md, k.toarray() - shift * md, subset_by_index=[n - m, n - 1])
        lam, vec = shift + 1.0 / mu[::-1], vec[:, ::-1]
    else:
        try:
            # A seeded start vector makes the solve reproducible run to run.
            v0 = np.random.default_rng(0).standard_normal(n)
            lam, vec = spla.eigsh(
                k, k=m, M=mm, sigma=shift, which="LM", mode="normal", maxiter=maxiter, v0=v0
            )
        except spla.ArpackNoConvergence as exc:
            done = len(exc.eigenvalues)
            raise SolverError(
                "fem",
                f"eigsh (shift-invert, sigma = {shift:.6g}) converged for only {done} of {m} "
                f"modes; try fewer modes or another mesh",
                mode=done + 1,
            ) from None
        except (RuntimeError, ValueError) as exc:
            raise SolverError("fem", f"eigsh (shift-invert) failed: {exc}") from None
        order = np.argsort(lam)
        lam, vec = lam[order], vec[:, order]

    # Rayleigh-Ritz on the computed subspace with the energy evaluated in deformation
    # coordinates: it removes the (L/h)^4 round-off that the assembled K and its factorisation
    # put into the eigenvalues (see FemModel.energy_matrix), and mass-normalises the modes.
    kr = model.energy_matrix(vec)
    mr = vec.T @ (mm @ vec)
    lam, q = scipy.linalg.eigh(kr, 0.5 * (mr + mr.T))
    vec = vec @ q
    vec = vec / np.sqrt(np.einsum("im,im->m", vec, mm @ vec))[None, :]
    n_rigid = min(model.n_rigid, m)
    if n_rigid and np.any(np.abs(lam[:n_rigid]) > RIGID_TOL * lam_ref):
        bad = int(np.argmax(np.abs(lam[:n_rigid]) > RIGID_TOL * lam_ref))
        raise SolverError(
            "fem",
            f"expected {model.n_rigid} rigid-body modes (one per pin) but mode {bad + 1} has "
            f"omega^2 = {lam[bad]:.6g} (rad/s)^2",
            mode=bad + 1,
        )
    if m > n_rigid and lam[n_rigid] <= RIGID_TOL * lam_ref:
        raise SolverError(
            "fem",
            f"found more rigid-body modes than the {model.n_rigid} pins give: a mechanism",
            mode=n_rigid + 1,
        )
    lam[:n_rigid] = 0.0
    kv = model.stiffness_action(vec)
    mv = mm @ vec
    res_norm = np.linalg.norm(kv - lam[None, :] * mv, axis=0)
    denom = np.linalg.norm(kv, axis=0)
    denom[:n_rigid] = lam_ref * np.linalg.norm(mv[:, :n_rigid], axis=0)
    residuals = res_norm / denom
    return EigenSolution(
        eigenvalues=lam,
        vectors=vec,
        residuals=residuals,
        path=path,
        shift=shift,
        reference=lam_ref,
    )
