"""The generalised eigenproblem K phi = omega^2 M phi of an assembled model.

Rigid-body modes, deflated exactly. In the coordinates of :mod:`fem.assembly` a pin's twist
has no stiffness and every other DOF has some: the null space of K is spanned exactly by the
pins' twists, one rigid-body mode per pin (the mobility of the open chain), at exactly 0 Hz.
The elastic modes are M-orthogonal to them (docs/FORMULATION.md (E.7)), so they have
``x_p = -M_pp^-1 M_pe x_e`` on the
pins' twists p and solve ``K_ee x_e = lambda S x_e`` on the other DOFs e, with
``S = M_ee - M_ep M_pp^-1 M_pe`` (the mass felt with the pins free) and K_ee positive definite
(one cantilever block per link, one k_T per joint spring).

The elastic problem is solved on the inverted pencil ``S x = mu K_ee x``, mu = 1 / lambda, whose
largest mu are the wanted modes, in the standard form Z^T S Z y = mu y with Z^T K_ee Z = I from
a banded Cholesky factorisation (``scipy.linalg.cholesky_banded``): densely (an SVD) for small
models, else with ARPACK (``scipy.sparse.linalg.eigsh``). K_ee being block diagonal, the
factorisation treats each link as a lone cantilever: no link's stiffness is added to
another's, so none is lost to rounding, however different their E I. The computed subspace is
then refined by Rayleigh-Ritz with the strain energy evaluated in deformation coordinates
(:meth:`FemModel.energy_matrix`), which removes the (L/h)^4 round-off that the assembled K
would put into the eigenvalues. Every product with M is taken in a factored form: that of
:meth:`FemModel.mass_action`, W^T (M_local (W x)), or without pins (R W)^T ((R W) x) with
M_local = R^T R (:func:`_mass_root`), the form the dense path works with.

The limit of inverting about 0: Lanczos resolves 1 / omega_k^2 to machine precision times
1 / omega_1^2 only; its vectors, refined by Rayleigh-Ritz, still give the modes to the mesh's
accuracy over spans of 1e17 in omega^2 (a very soft spring or a very slender link under a
heavy body, beside kHz modes). A request spanning more than :data:`SPREAD_LIMIT` / eps is
refused.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple, TypeVar

import numpy as np
import scipy.linalg
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.linalg.blas import dtbsv
from scipy.sparse._sparsetools import (
    csc_matvec,
    csr_matmat,
    csr_matmat_maxnnz,
    csr_matvec,
    csr_plus_csr,
    csr_tocsc,
)

from fem.assembly import POSTURE_FREE_CACHE_SIZE, FemModel, PostureFree
from flexmodes.errors import OptionError, SolverError
from flexmodes.model import check_modes

#: Models of at most this many DOFs are solved densely: below it the dense path (an SVD) is
#: faster than ARPACK on the three-link arm (both Timoshenko and Euler-Bernoulli, 10 modes,
#: one BLAS thread: measured crossover between 84 and 126 DOFs; at 231 DOFs, the half mesh of
#: 22 elements a link, ARPACK takes 7 ms where the SVD took 16).
DENSE_MAX_DOF = 100

EIGEN_PATHS: tuple[str, ...] = ("auto", "dense", "sparse")

T = TypeVar("T")

#: Largest machine precision times omega_k^2 / omega_1^2 (omega_1 the lowest elastic mode)
#: for which mode k is returned. Inverting about 0 resolves 1 / omega_k^2 in Lanczos' own
#: eigenvalues only to machine precision times 1 / omega_1^2; the Rayleigh-Ritz step on its
#: vectors recovers them (measured on random arms up to 180, i.e. modes spanning 8e17 in
#: omega^2: 1e-7, the mesh's own error). Beyond 1000 nothing was measured, and fem refuses.
SPREAD_LIMIT = 1e3


@dataclass(frozen=True, eq=False)
class EigenSolution:
    """Lowest eigenpairs of a model.

    Attributes
    ----------
    eigenvalues : ndarray, shape (m,)
        omega^2, rad^2/s^2, ascending; the rigid-body modes (one per pin) first, exactly 0.0.
    vectors : ndarray, shape (N, m)
        Mass-normalised modes (phi^T M phi = 1).
    residuals : ndarray, shape (m,)
        ||K phi - omega^2 M phi|| / ||K phi|| (2-norms), with K phi from element forces
        (:meth:`FemModel.stiffness_action`); 0 for a rigid-body mode (K phi = 0 exactly).
    backward_errors : ndarray, shape (m,)
        Normwise backward error of each pair, ||K phi - lambda M phi||_1 /
        ((||K||_1 + |lambda| ||M||_1) ||phi||_1): the pair is exact for a model whose K and M
        are perturbed by that much relative to their norms (docs/FORMULATION.md (E.10)).
    path : str
        ``"dense"`` or ``"sparse"``.
    shift : float
        0.0: the elastic problem is inverted about 0 (its stiffness is positive definite).
    n_rigid : int
        Rigid-body modes among the ``m``.
    condition : float
        Estimated 1-norm condition number of the diagonally scaled stiffness K_ee (NaN when
        no elastic mode was asked for); machine precision times it is the relative accuracy
        to which a solve with it is known.
    """

    eigenvalues: np.ndarray
    vectors: np.ndarray
    residuals: np.ndarray
    backward_errors: np.ndarray
    path: str
    shift: float
    n_rigid: int
    condition: float = float("nan")

    @property
    def frequencies_hz(self) -> np.ndarray:
        """omega / (2 pi), Hz, shape (m,)."""
        return np.sqrt(self.eigenvalues) / (2.0 * np.pi)


def check_mode_count(model: FemModel, modes: int) -> int:
    """Return ``modes`` if it is an integer in 1..N, else raise ``ValueError``
    (:class:`~flexmodes.errors.OptionError` for more than N)."""
    modes = check_modes(modes)
    if modes > model.n_dof:
        # an impossible request for this model, not a solver failure (exit status 2)
        raise OptionError(
            "modes",
            str(modes),
            f"at most {model.n_dof}, the degrees of freedom of fem's model at "
            f"{_mesh_text(model.elements)} elements a link (use more elements)",
        )
    return int(modes)


def _mesh_text(elements: tuple[int, ...]) -> str:
    return str(elements[0]) if len(set(elements)) == 1 else str(list(elements))


@dataclass(frozen=True, eq=False)
class _Partition:
    """The pins' twists p and the other DOFs e, and the operators the solve needs.

    Every product with M goes through the factored form of :meth:`FemModel.mass_action`;
    the pins' part of an elastic mode is ``x_p = -M_pp^-1 M_pe x_e`` with M_pe x_e formed as
    (W e_p)^T M_local (W x), the rigid field of each pin against the inertia forces.
    """

    model: FemModel
    free: np.ndarray
    pins: np.ndarray
    k_ee: sp.csr_matrix
    pin_forces: np.ndarray  # (A, r): M_local W e_p
    m_pp: np.ndarray  # (r, r)

    def lift(self, x_e: np.ndarray) -> np.ndarray:
        """The full vectors [x_e; x_p] with x_p = -M_pp^-1 M_pe x_e, shape (N, m)."""
        x_e = np.asarray(x_e, float).reshape(len(self.free), -1)
        x = np.zeros((self.model.n_dof, x_e.shape[1]))
        x[self.free] = x_e
        if len(self.pins):
            # x_p from the rigid fields' inner products with the inertia forces, refined
            # twice with the whole vector: for a mode of a light link beside a heavy one the
            # first products are large terms that cancel (the heavy link's motion through the
            # light link's tip), those of [x_e; x_p] are not (x_p has stilled the heavy link).
            # One solve left the modes' momentum 1.5e-4 off zero on such an arm.
            for _ in range(3):
                residual = self.pin_forces.T @ self.model.absolute(x)
                x[self.pins] -= np.linalg.solve(self.m_pp, residual)
        return x

    def schur_mass(self, x_e: np.ndarray) -> np.ndarray:
        """S x_e, S = M_ee - M_ep M_pp^-1 M_pe, as P^T M P x_e with P x_e = [x_e; x_p]
        (:meth:`lift`), shape of x_e. P^T y = y_e - M_ep M_pp^-1 y_p: y_p = (M P x_e)_p
        vanishes but for rounding, and keeping its term keeps S symmetric to rounding."""
        y = self.model.mass_action(self.lift(x_e))
        out = y[self.free]
        if len(self.pins):
            z = np.linalg.solve(self.m_pp, y[self.pins])
            out = out - self.model.absolute_transpose(self.pin_forces @ z)[self.free]
        return out.reshape(np.shape(x_e))


def _partition(model: FemModel) -> _Partition:
    n = model.n_dof
    pins = np.asarray(model.pin_dofs, dtype=int)
    is_free = np.ones(n, dtype=bool)
    is_free[pins] = False
    free = np.flatnonzero(is_free)
    if len(pins):
        unit = np.zeros((n, len(pins)))
        unit[pins, np.arange(len(pins))] = 1.0
        fields = model.absolute(unit)
        forces = np.asarray(model.local_mass @ fields)
        m_pp = fields.T @ forces
    else:
        forces, m_pp = np.zeros((model.local_mass.shape[0], 0)), np.zeros((0, 0))
    return _Partition(
        model=model,
        free=free,
        pins=pins,
        k_ee=_without_pins(model.stiffness, free),
        pin_forces=forces,
        m_pp=0.5 * (m_pp + m_pp.T),
    )


def _without_pins(stiffness: sp.csr_matrix, free: np.ndarray) -> sp.csr_matrix:
    """K_ee: K without the pins' rows and columns, which hold no entries (a pin's twist has
    no stiffness, :class:`FemModel`), so that removing them renumbers the columns and drops
    empty rows; K itself when there is no pin."""
    n = stiffness.shape[0]
    if len(free) == n:
        return stiffness
    renumber = np.full(n, -1, dtype=stiffness.indices.dtype)
    renumber[free] = np.arange(len(free), dtype=stiffness.indices.dtype)
    indptr = np.concatenate([[0], stiffness.indptr[free + 1]]).astype(stiffness.indptr.dtype)
    out = sp.csr_matrix(
        (stiffness.data, renumber[stiffness.indices], indptr), shape=(len(free), len(free))
    )
    out.has_sorted_indices = stiffness.has_sorted_indices
    return out


@dataclass(frozen=True, eq=False)
class ScaledCholesky:
    """Banded Cholesky factorisation of D A D, D ~ diag(A)^(-1/2) in powers of two, for a
    sparse symmetric positive definite A (``scipy.linalg.cholesky_banded``, LAPACK's dpbtrf).

    Cholesky's rounding does not depend on the scaling, but the condition number that governs
    it is that of the scaled matrix (van der Sluis), which :meth:`condition` estimates.

    Attributes
    ----------
    scale : ndarray, shape (n,)
        The diagonal of D.
    factor : ndarray, shape (u + 1, n)
        Upper banded Cholesky factor of D A D in LAPACK's storage.
    norm : float
        ||D A D||_1.
    """

    scale: np.ndarray
    factor: np.ndarray
    norm: float

    @classmethod
    def of(cls, matrix: sp.spmatrix) -> ScaledCholesky:
        """Factorise ``matrix``; ``numpy.linalg.LinAlgError`` when it is not positive definite."""
        matrix = sp.csr_matrix(matrix)
        if not matrix.has_canonical_format:
            matrix = matrix.copy()
            matrix.sum_duplicates()
        n = matrix.shape[0]
        diagonal = matrix.diagonal()
        if not np.all(diagonal > 0.0):
            raise np.linalg.LinAlgError("the stiffness has a diagonal entry <= 0")
        # Powers of two nearest diag^(-1/2): scaling by them is exact, so the factor is the
        # unscaled matrix's, bit for bit, up to exponents. Any other scaling rounds every
        # entry and breaks the exact cancellations of the element matrices (their rows sum
        # to zero on rigid motions): the two-link arm at 3000 elements a link lost 3.4e-6
        # with diag^(-1/2) itself, 1e-8 without scaling.
        scale = np.exp2(np.round(-0.5 * np.log2(diagonal)))
        # D A D and its upper band straight from the CSR arrays (no sparse products)
        rows = np.repeat(np.arange(n), np.diff(matrix.indptr))
        cols = matrix.indices
        scaled = matrix.data * scale[rows] * scale[cols]
        upper = cols >= rows
        offset = cols[upper] - rows[upper]
        u = int(np.max(offset, initial=0))
        ab = np.zeros((u + 1, n))
        ab[u - offset, cols[upper]] = scaled[upper]
        factor = scipy.linalg.cholesky_banded(ab, lower=False, check_finite=False)
        norm = float(np.bincount(cols, weights=np.abs(scaled), minlength=n).max(initial=0.0))
        return cls(scale=scale, factor=factor, norm=norm)

    def solve(self, b: np.ndarray) -> np.ndarray:
        """A^-1 b = D (D A D)^-1 D b, for b of shape (n,) or (n, m)."""
        d = self.scale if np.ndim(b) == 1 else self.scale[:, None]
        return d * scipy.linalg.cho_solve_banded((self.factor, False), d * b, check_finite=False)

    def whiten(self, y: np.ndarray, *, transpose: bool = False) -> np.ndarray:
        """Z y (or Z^T y with ``transpose``), Z = D U^-1: a banded triangular solve (LAPACK
        dtbtrs), for y of shape (n,) or (n, m)."""
        y = np.asarray(y, float)
        b = y.reshape(len(self.scale), -1)
        if transpose:
            b = self.scale[:, None] * b
        out, info = scipy.linalg.lapack.dtbtrs(
            self.factor, b, uplo="U", trans="T" if transpose else "N"
        )
        if info != 0:
            raise np.linalg.LinAlgError(f"dtbtrs failed (info {info})")
        if not transpose:
            out = self.scale[:, None] * out
        return out.reshape(y.shape)

    def whitening(self) -> np.ndarray:
        """Z = D U^-1 (D A D = U^T U), so that Z^T A Z = I; dense, shape (n, n)."""
        n = len(self.scale)
        u = self.factor.shape[0] - 1
        upper = np.zeros((n, n))
        for k in range(u + 1):  # the k-th superdiagonal from row k of the banded storage
            idx = np.arange(n - (u - k))
            upper[idx, idx + (u - k)] = self.factor[k, u - k :]
        inverse = scipy.linalg.solve_triangular(upper, np.eye(n), lower=False)
        return self.scale[:, None] * inverse

    def condition(self) -> float:
        """Estimate of the 1-norm condition number of D A D (:func:`onenorm_estimate` of its
        inverse, the same on every call)."""
        n = len(self.scale)

        def inverse(b: np.ndarray) -> np.ndarray:
            return scipy.linalg.cho_solve_banded((self.factor, False), b, check_finite=False)

        return float(self.norm * onenorm_estimate(inverse, n))


def eigen(
    model: FemModel, *, modes: int, path: str = "auto", maxiter: int | None = None
) -> EigenSolution:
    """The ``modes`` lowest eigenpairs of ``model``.

    Parameters
    ----------
    model : FemModel
    modes : int
        How many, 1 <= modes <= N (the rigid-body modes count).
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
        When ARPACK does not converge, a factorisation fails, or the requested modes span
        more than inverting about 0 resolves (:data:`SPREAD_LIMIT`).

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
    m = check_mode_count(model, modes)
    if path not in EIGEN_PATHS:
        raise ValueError(f"path must be one of {', '.join(EIGEN_PATHS)}; got {path!r}")
    pairs = _pairs(model, m, path=path, maxiter=maxiter, condition=True)
    lam, vectors = pairs.eigenvalues, pairs.vectors
    kv = model.stiffness_action(vectors)
    root = pairs.mass_root
    if root is None:
        root_t = None
        mv = model.mass_action(vectors)
    else:
        root_t = _csr_transpose(root)  # for M phi and ||M||_1 both
        mv = root_t @ (root @ vectors)
    res = kv - lam[None, :] * mv
    k_norm = _derived(model, "stiffness norm", lambda: _norm_1(model.stiffness))
    m_norm = _mass_norm(model, root, root_t)
    backward = np.abs(res).sum(axis=0) / (
        (k_norm + np.abs(lam) * m_norm) * np.abs(vectors).sum(axis=0)
    )
    k_phi = np.linalg.norm(kv, axis=0)
    residuals = np.where(k_phi > 0, np.linalg.norm(res, axis=0) / np.where(k_phi > 0, k_phi, 1), 0)
    return EigenSolution(
        eigenvalues=lam,
        vectors=vectors,
        residuals=residuals,
        backward_errors=backward,
        path=pairs.path,
        shift=0.0,
        n_rigid=pairs.n_rigid,
        condition=pairs.condition,
    )


class _Pairs(NamedTuple):
    """What :func:`_pairs` computes: the eigenpairs without their residuals."""

    eigenvalues: np.ndarray
    vectors: np.ndarray
    path: str
    n_rigid: int
    condition: float
    #: R W with M = (R W)^T (R W) where the sparse path made it (:func:`_mass_root`)
    mass_root: sp.csr_matrix | None


def eigenvalues(model: FemModel, *, modes: int) -> np.ndarray:
    """The ``modes`` lowest eigenvalues omega^2 (rad^2/s^2, ascending) of ``model``, as
    :func:`eigen` computes them, without its residuals, backward errors and condition
    estimate (for a comparison mesh, whose modes are not returned).

    Examples
    --------
    >>> from flexmodes import Joint, Link, Manipulator, Material, Rectangle
    >>> steel = Material(youngs_modulus=210e9, density=7800.0, poisson_ratio=0.3)
    >>> link = Link(length=1.0, material=steel, section=Rectangle(width=0.02, thickness=0.01))
    >>> arm = Manipulator(name="cantilever", links=(link,), joints=(Joint(),))
    >>> import numpy as np
    >>> from fem import assemble
    >>> from fem.spectrum import eigen, eigenvalues
    >>> model = assemble(arm, theory="euler-bernoulli", elements=16)
    >>> bool(np.array_equal(eigenvalues(model, modes=2), eigen(model, modes=2).eigenvalues))
    True
    """
    m = check_mode_count(model, modes)
    return _pairs(model, m, path="auto", maxiter=None, condition=False).eigenvalues


def _pairs(model: FemModel, m: int, *, path: str, maxiter: int | None, condition: bool) -> _Pairs:
    """The eigenpairs of :func:`eigen` (``modes`` checked), with the condition estimate of the
    stiffness when ``condition``."""
    part = _partition(model)
    n, n_e = model.n_dof, len(part.free)
    r = min(model.n_rigid, m)
    m_e = m - r
    if path == "auto":
        path = "dense" if (n_e <= DENSE_MAX_DOF or m_e > n_e // 2) else "sparse"
    if path == "sparse" and m_e >= n_e - 1:
        raise ValueError(f"the sparse path needs modes < {n_e - 1 + r}; got {m}")

    vectors = np.zeros((n, m))
    lam = np.zeros(m)
    if r:
        # The rigid-body modes: the pins' twists, M-orthonormalised (M_pp = C C^T).
        try:
            c = np.linalg.cholesky(part.m_pp)
        except np.linalg.LinAlgError:
            raise SolverError("fem", "the mass of the pinned joints is singular") from None
        basis = scipy.linalg.solve_triangular(c, np.eye(len(part.pins)), lower=True).T
        vectors[np.ix_(part.pins, np.arange(r))] = basis[:, :r]
    estimate = float("nan")
    root = None
    if m_e:
        try:
            factor = _stiffness_factor(model, part.k_ee)
            if condition:
                estimate = _stiffness_condition(model, factor)
            if path == "dense":
                x_e = _dense(part, factor, m_e)
            else:
                if len(part.pins) == 0:
                    root = _mass_root(model)
                x_e = _sparse(part, factor, m_e, r, maxiter, root)
        except np.linalg.LinAlgError as exc:
            raise SolverError(
                "fem", f"the factorisation of the model failed ({exc}); try another mesh"
            ) from None
        lam[r:], vectors[:, r:] = _ritz(model, part.lift(x_e), r, root)
        spread = lam[r:] / lam[r]
        beyond = np.flatnonzero(np.finfo(float).eps * spread > SPREAD_LIMIT)
        if len(beyond):
            k = r + int(beyond[0])
            raise SolverError(
                "fem",
                f"the requested modes span {spread[-1]:.1e} in omega^2 (the lowest elastic "
                f"one at {np.sqrt(lam[r]) / (2 * np.pi):.3g} Hz): beyond what the inverse "
                f"iteration resolves in double precision from mode {k + 1} on; ask for at "
                f"most {k} modes or use the exact solver (--solver analytic)",
                mode=k + 1,
            )
    return _Pairs(
        eigenvalues=lam,
        vectors=vectors,
        path=path,
        n_rigid=r,
        condition=estimate,
        mass_root=root,
    )


def _norm_1(matrix: sp.csr_matrix) -> float:
    """||A||_1 of a CSR matrix: its largest absolute column sum, exactly."""
    sums = np.bincount(matrix.indices, weights=np.abs(matrix.data), minlength=matrix.shape[1])
    return float(sums.max(initial=0.0))


def _mass_norm(
    model: FemModel, root: sp.csr_matrix | None = None, root_t: sp.csr_matrix | None = None
) -> float:
    """||M||_1: from M = root^T root assembled when ``root`` (R W, :func:`_mass_root`) is
    given (``root_t`` its transpose, CSR, when made already), else estimated from products
    with M (:func:`onenorm_estimate`; M is symmetric)."""
    n = model.n_dof
    if root is None:
        return onenorm_estimate(model.mass_action, n)
    if root_t is None:
        root_t = _csr_transpose(root)
    if n <= EXACT_NORM_MAX_DOF:
        return _norm_1(_csr_product(root_t, root))
    return onenorm_estimate(lambda x: root_t @ (root @ x), n)


def onenorm_estimate(product: Callable[[np.ndarray], np.ndarray], n: int) -> float:
    """An estimate of ||A||_1 of a symmetric n x n matrix A from products with it, the same
    on every call: scipy's ``onenormest`` (Higham and Tisseur's block estimator) with one
    vector.

    With its default two vectors ``onenormest`` draws the second from NumPy's global random
    state: its estimates then differ from run to run and a solve would consume (and depend
    on) the caller's random numbers; with one vector it draws none. The estimate is a lower
    bound of ||A||_1, in practice within a factor 3 of it and mostly equal (Higham, Accuracy
    and Stability of Numerical Algorithms, 2nd ed., Section 15.3); at most 4 dense columns it
    is computed exactly.

    Parameters
    ----------
    product : callable
        ``x -> A @ x`` for x of shape (n,) and (n, k).
    n : int

    Returns
    -------
    float

    Examples
    --------
    >>> import numpy as np
    >>> from fem.spectrum import onenorm_estimate
    >>> a = np.array([[2.0, -1.0, 0.0], [-1.0, 2.0, -1.0], [0.0, -1.0, 2.0]])
    >>> onenorm_estimate(lambda x: a @ x, 3)  # max column sum |2| + |-1| + |-1|
    4.0
    """
    if n <= 4:
        return float(np.abs(product(np.eye(n))).sum(axis=0).max(initial=0.0))
    # A^T = A: the same product serves both
    op = spla.LinearOperator(
        (n, n), matvec=product, rmatvec=product, matmat=product, rmatmat=product, dtype=float
    )
    return float(spla.onenormest(op, t=1))


def _csr_product(a: sp.csr_matrix, b: sp.csr_matrix) -> sp.csr_matrix:
    """``a @ b`` of two CSR matrices with 32-bit indices: scipy.sparse's own compiled
    product (``csr_matmat``), bit for bit, without its Python-side conversions and checks,
    which cost ten times the product at these sizes (tests/fem/test_fixed_costs.py)."""
    rows, cols = a.shape[0], b.shape[1]
    nnz = csr_matmat_maxnnz(rows, cols, a.indptr, a.indices, b.indptr, b.indices)
    indptr = np.empty(rows + 1, dtype=a.indptr.dtype)
    indices = np.empty(nnz, dtype=a.indptr.dtype)
    data = np.empty(nnz)
    csr_matmat(
        rows, cols, a.indptr, a.indices, a.data, b.indptr, b.indices, b.data, indptr, indices, data
    )
    return sp.csr_matrix((data, indices, indptr), shape=(rows, cols), copy=False)


def _csr_sum(a: sp.csr_matrix, b: sp.csr_matrix) -> sp.csr_matrix:
    """``a + b`` of two CSR matrices of one shape (``csr_plus_csr``, as :func:`_csr_product`);
    explicit zeros kept (scipy prunes only the unused tail of the arrays)."""
    rows, cols = a.shape
    size = a.nnz + b.nnz
    indptr = np.empty(rows + 1, dtype=a.indptr.dtype)
    indices = np.empty(size, dtype=a.indptr.dtype)
    data = np.empty(size)
    csr_plus_csr(
        rows, cols, a.indptr, a.indices, a.data, b.indptr, b.indices, b.data, indptr, indices, data
    )
    used = int(indptr[-1])
    return sp.csr_matrix((data[:used], indices[:used], indptr), shape=(rows, cols), copy=False)


def _csr_transpose(a: sp.csr_matrix) -> sp.csr_matrix:
    """``a.T`` as a CSR matrix (``csr_tocsc``, as :func:`_csr_product`)."""
    rows, cols = a.shape
    indptr = np.empty(cols + 1, dtype=a.indptr.dtype)
    indices = np.empty(a.nnz, dtype=a.indptr.dtype)
    data = np.empty(a.nnz)
    csr_tocsc(rows, cols, a.indptr, a.indices, a.data, indptr, indices, data)
    return sp.csr_matrix((data, indices, indptr), shape=(cols, rows), copy=False)


def _compiled(*matrices: sp.csr_matrix) -> bool:
    """Whether :func:`_csr_product` and its kin take these matrices: CSR, canonical, with
    indices of one 32-bit type."""
    return all(
        getattr(a, "format", None) == "csr"
        and a.has_canonical_format
        and a.indptr.dtype == np.int32
        and a.indices.dtype == np.int32
        for a in matrices
    )


def _dense(part: _Partition, factor: ScaledCholesky, m_e: int) -> np.ndarray:
    """The ``m_e`` lowest elastic modes on the other DOFs, densely (n_e, m_e).

    With Z^T K_ee Z = I (:meth:`ScaledCholesky.whitening`) the inverted pencil is
    Z^T S Z y = mu y = B^T B y, B = R W [Z; -M_pp^-1 M_pe Z] and M_local = R^T R: the
    singular values of B are sqrt(mu). Working with B rather than Z^T S Z keeps the factored
    form of M (see :class:`FemModel`) and halves the exponent of the spread of the spectrum in
    the rounding of the small mu.
    """
    z = factor.whitening()
    r_factor = _local_mass_factor(part.model)
    # M_local = D^-1 U^T U D^-1, so R = U D^-1
    w = part.model.absolute(part.lift(z)) / r_factor.scale[:, None]
    u = r_factor.factor.shape[0] - 1
    b = np.zeros_like(w)
    for k in range(u + 1):  # banded upper-triangular product, superdiagonal by superdiagonal
        off = u - k
        b[: len(w) - off] += r_factor.factor[k, off:, None] * w[off:]
    vt = scipy.linalg.svd(b, full_matrices=False, check_finite=False)[2]
    return z @ vt[:m_e].T


#: Largest model whose ||M||_1 is computed from M assembled as (R W)^T (R W)
#: (:func:`_mass_norm`); above, estimated from products (the assembled M would hold more
#: memory than the model).
EXACT_NORM_MAX_DOF = 20_000


def _mass_root(model: FemModel) -> sp.csr_matrix:
    """R W, with M_local = R^T R (R = U D^-1 from the scaled banded Cholesky factor D M_local D
    = U^T U) and W the model's motion map, so that M = (R W)^T (R W); shape (A, N), about 7
    entries a row.

    Applying M as (R W)^T ((R W) x) takes two sparse products where the factored
    W^T (M_local (W x)) takes six: fewer fixed costs at small sizes, fewer passes over memory
    at large ones. It is the factored form still (M is never summed entry by entry, see
    :class:`FemModel`), the one the dense path uses (:func:`_dense`).
    """
    local = _local_mass_root(model)
    parts = (model.selection, model.rigid_fields, model.frames, local)
    if not _compiled(*parts):
        motion = model.selection + model.rigid_fields @ model.frames  # W, not kept on the model
        return (local @ motion).tocsr()
    return _csr_product(local, _csr_sum(model.selection, _csr_product(*parts[1:3])))


def _local_mass_root(model: FemModel) -> sp.csr_matrix:
    """R = U D^-1 with M_local = R^T R (:func:`_mass_root`), shape (A, A), banded upper
    triangular; posture-free, kept with the model's posture-free part (:func:`_derived`)."""
    return _derived(model, "local mass root", lambda: _upper_root(_local_mass_factor(model)))


def _upper_root(local: ScaledCholesky) -> sp.csr_matrix:
    u = local.factor.shape[0] - 1
    n = len(local.scale)
    # LAPACK's upper band storage: row k holds the superdiagonal u - k
    upper = sp.dia_matrix((local.factor, np.arange(u, -1, -1)), shape=(n, n))
    return (upper @ sp.diags(1.0 / local.scale)).tocsr()


def _local_mass_factor(model: FemModel) -> ScaledCholesky:
    """:class:`ScaledCholesky` of M_local (posture-free, :func:`_derived`)."""
    return _derived(model, "local mass factor", lambda: ScaledCholesky.of(model.local_mass))


def _stiffness_factor(model: FemModel, k_ee: sp.csr_matrix) -> ScaledCholesky:
    """:class:`ScaledCholesky` of K_ee (posture-free, :func:`_derived`)."""
    return _derived(model, "stiffness factor", lambda: ScaledCholesky.of(k_ee))


def _stiffness_condition(model: FemModel, factor: ScaledCholesky) -> float:
    """:meth:`ScaledCholesky.condition` of K_ee's factor (posture-free, :func:`_derived`)."""
    return _derived(model, "stiffness condition", factor.condition)


#: Posture-free parts whose derived factorisations are kept (:func:`_derived`), as many as
#: fem.assembly keeps: each holds two banded factors and R of a model of at most
#: fem.assembly.PATTERN_CACHE_MAX triplets (0.75 MB at the limit).
DERIVED_CACHE_SIZE = POSTURE_FREE_CACHE_SIZE

_DERIVED: OrderedDict[int, tuple[PostureFree, dict[str, Any]]] = OrderedDict()
_DERIVED_LOCK = threading.Lock()


def _derived(model: FemModel, name: str, make: Callable[[], T]) -> T:
    """What ``make`` computes from the posture-free part of ``model`` alone (K_ee's and
    M_local's factorisations, K_ee's condition estimate, ||K||_1), computed once for every posture
    of an arm: kept with :attr:`FemModel.fixed` when fem.assembly caches that part (a model
    small enough to share it), for the :data:`DERIVED_CACHE_SIZE` most recent ones; computed
    afresh otherwise. The factors' arrays are made read-only."""
    fixed = model.fixed
    if fixed is None or not fixed.shared:
        return make()
    key = id(fixed)  # the entry holds ``fixed`` itself, so the id is not reused meanwhile
    with _DERIVED_LOCK:  # threads of one process (a dask worker's) share the store
        entry = _DERIVED.get(key)
        if entry is None or entry[0] is not fixed:
            entry = (fixed, {})
            _DERIVED[key] = entry
            while len(_DERIVED) > DERIVED_CACHE_SIZE:
                _DERIVED.popitem(last=False)
        _DERIVED.move_to_end(key)
        store = entry[1]
        if name in store:
            return store[name]
    value = make()
    if isinstance(value, ScaledCholesky):
        for a in (value.scale, value.factor):
            a.flags.writeable = False
    elif isinstance(value, sp.csr_matrix):
        for a in (value.data, value.indices, value.indptr):
            a.flags.writeable = False
    with _DERIVED_LOCK:
        return store.setdefault(name, value)


class _WhitenedMass(spla.LinearOperator):
    """Z^T S Z for ARPACK, Z = D U^-1 (:meth:`ScaledCholesky.whiten`), in as few Python calls
    a product as it takes: the Lanczos steps of a small model cost their calls, not their
    arithmetic (34 steps of 46 us on the three-link arm at 22 el/link, 13 us of them
    arithmetic).

    The products are those of :meth:`ScaledCholesky.whiten` and of scipy.sparse's matrix
    times vector, bit for bit: LAPACK's dtbtrs is BLAS dtbsv for one right-hand side, here
    called directly, and scipy.sparse's product of a CSR (CSC) matrix with a vector is its
    compiled ``csr_matvec`` (``csc_matvec``), here called on the matrix's own arrays into a
    buffer (tests/fem/test_fixed_costs.py checks both against the public calls).

    Without pins S = M = (R W)^T (R W), M_local = R^T R: two sparse products a step (the
    dense path's factored form, :func:`_dense`) where the factored W^T M_local W takes six.
    With pins, S is :meth:`_Partition.schur_mass`.
    """

    def __init__(
        self, part: _Partition, factor: ScaledCholesky, root: sp.csr_matrix | None
    ) -> None:
        n_e = len(part.free)
        super().__init__(dtype=np.dtype(float), shape=(n_e, n_e))
        self._part = part
        self._band = factor.factor.shape[0] - 1
        self._factor = factor.factor
        self._scale = factor.scale
        self._root = root
        if root is not None:
            self._buffer = np.empty(root.shape[0])
            self._out = np.empty(n_e)

    def matvec(self, x: np.ndarray) -> np.ndarray:
        """Z^T S Z x, x of shape (n_e,) (ARPACK's vectors; no checks of shape or type)."""
        u, ab, scale = self._band, self._factor, self._scale
        z = dtbsv(u, ab, x)
        z *= scale
        root = self._root
        if root is None:
            s = np.ascontiguousarray(self._part.schur_mass(z))
        else:
            rows, cols = root.shape
            buffer, s = self._buffer, self._out
            buffer.fill(0.0)
            csr_matvec(rows, cols, root.indptr, root.indices, root.data, z, buffer)
            s.fill(0.0)
            # (R W)^T b: the CSC product of the transpose, on the same arrays
            csc_matvec(cols, rows, root.indptr, root.indices, root.data, buffer, s)
        s = s * scale
        return dtbsv(u, ab, s, trans=1, overwrite_x=1)

    def _matvec(self, x: np.ndarray) -> np.ndarray:
        return self.matvec(np.ascontiguousarray(x, dtype=float).ravel())


def _sparse(
    part: _Partition,
    factor: ScaledCholesky,
    m_e: int,
    r: int,
    maxiter: int | None,
    root: sp.csr_matrix | None = None,
) -> np.ndarray:
    """The ``m_e`` lowest elastic modes with ARPACK (n_e, m_e).

    On the standard symmetric form Z^T S Z y = mu y, Z^T K_ee Z = I (:meth:`ScaledCholesky.
    whiten`), x = Z y: the inversion about 0 as in shift-invert mode, but with Lanczos in the
    Euclidean inner product. ARPACK's generalised mode orthogonalises in the S inner product,
    which loses orthogonality when S is ill conditioned (a light link between pins beside a
    heavy one: S-Gram matrices 4 % off the identity, modes missed).
    """
    n_e = len(part.free)
    op = _WhitenedMass(part, factor, root)
    # A seeded start vector makes the solve reproducible run to run.
    v0 = np.random.default_rng(0).standard_normal(n_e)
    ncv = None  # ARPACK's default, max(2 m + 1, 20)
    for attempt in range(2):
        try:
            mu, vec = spla.eigsh(op, k=m_e, which="LA", maxiter=maxiter, v0=v0, ncv=ncv)
            break
        except spla.ArpackNoConvergence as exc:
            done = len(exc.eigenvalues)
            raise SolverError(
                "fem",
                f"eigsh (inverse iteration about 0) converged for only {done} of {m_e} "
                "elastic modes; try fewer modes or another mesh",
                mode=r + done + 1,
            ) from None
        except (RuntimeError, ValueError) as exc:
            # ARPACK's "no shifts could be applied" (close or repeated eigenvalues, more of
            # them than the restart can hold): once more with twice the Lanczos vectors.
            if attempt == 0 and "No shifts could be applied" in str(exc):
                ncv = min(n_e, 4 * m_e + 1)
                if ncv > m_e + 1:
                    continue
            raise SolverError("fem", f"eigsh failed: {exc}") from None
    return factor.whiten(vec[:, np.argsort(-mu)])


#: Vectors whose normalised coupling |k_ij| / sqrt(k_ii k_jj) or |m_ij| / sqrt(m_ii m_jj) is
#: below this are not mixed by the Rayleigh-Ritz step: leaving such a coupling out moves the
#: eigenvalues by its square, 1e-12 relative at most.
COUPLING = 1e-6


def _clusters(coupled: np.ndarray) -> np.ndarray:
    """The connected components of the symmetric boolean matrix ``coupled`` (m, m): each
    vertex's label, the smallest vertex of its component, shape (m,).

    The reachability closure by repeated squaring, log2(m) boolean products of m x m
    matrices (m is the number of requested modes).
    """
    m = len(coupled)
    reach = coupled | np.eye(m, dtype=bool)
    while True:
        wider = (reach.astype(np.int64) @ reach.astype(np.int64)) > 0
        if np.array_equal(wider, reach):
            break
        reach = wider
    return np.argmax(reach, axis=1)


def _ritz(
    model: FemModel, x: np.ndarray, r: int, root: sp.csr_matrix | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Rayleigh-Ritz on the span of the elastic vectors ``x`` (N, m_e): eigenvalues ascending
    and mass-normalised vectors, with the strain energy in deformation coordinates.

    The projected pencil is solved cluster by cluster: the vectors coupled above
    :data:`COUPLING` (nearly equal eigenvalues, or modes the eigen solve left mixed) go
    through one small ``eigh`` together, every other vector keeps its own Rayleigh quotient.
    One ``eigh`` of all of them would put errors of machine precision times the largest
    eigenvalue into every one, and the requested modes can span 1e14 and more (a soft spring's
    or a slender link's 1e-6 Hz beside a stiff link's kHz): a lowest mode lost 3 % that way.
    """
    kr = model.energy_matrix(x)
    if root is None:
        mr = x.T @ model.mass_action(x)
    else:  # x^T M x = (R W x)^T (R W x), M's factored form in one product (_mass_root)
        rx = root @ x
        mr = rx.T @ rx
    mr = 0.5 * (mr + mr.T)
    m_e = x.shape[1]
    kd, md = np.diag(kr), np.diag(mr)
    if not (np.all(md > 0.0) and np.all(kd >= 0.0)):
        raise SolverError("fem", "the computed modes are not independent; try another mesh")
    with np.errstate(divide="ignore", invalid="ignore"):
        coupled = (np.abs(kr) > COUPLING * np.sqrt(np.outer(kd, kd))) | (
            np.abs(mr) > COUPLING * np.sqrt(np.outer(md, md))
        )
    group = _clusters(coupled)
    lam = np.empty(m_e)
    q = np.zeros((m_e, m_e))
    sizes = np.bincount(group, minlength=m_e)
    # a vector coupled to no other: its own Rayleigh quotient, M-normalised (what eigh of
    # the 1 x 1 pencil gives, without a LAPACK call each)
    alone = np.flatnonzero(sizes[group] == 1)
    lam[alone] = kd[alone] / md[alone]
    q[alone, alone] = 1.0 / np.sqrt(md[alone])
    for g in np.flatnonzero(sizes > 1):
        members = np.flatnonzero(group == g)
        try:
            lam[members], q[np.ix_(members, members)] = scipy.linalg.eigh(
                kr[np.ix_(members, members)], mr[np.ix_(members, members)], check_finite=False
            )
        except np.linalg.LinAlgError as exc:
            raise SolverError(
                "fem", f"the computed modes are not independent ({exc}); try another mesh"
            ) from None
    order = np.argsort(lam, kind="stable")
    lam, q = lam[order], q[:, order]
    if not lam[0] > 0.0:
        raise SolverError(
            "fem",
            f"an elastic mode came out with omega^2 = {lam[0]:.3g} (rad/s)^2 <= 0; "
            "try another mesh or the exact solver",
            mode=r + 1,
        )
    vec = x @ q
    if root is None:
        norms = np.einsum("im,im->m", vec, model.mass_action(vec))
    else:
        norms = np.einsum("im,im->m", rv := root @ vec, rv)
    vec = vec / np.sqrt(norms)[None, :]
    return lam, vec
