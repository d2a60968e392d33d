"""Comparison primitives: MAC matrices, mode pairing and frequency differences.

Two :class:`~flexmodes.results.ModalResult` objects are compared through the global
displacements of their modes at the common stations (:func:`flexmodes.model.stations`), so a
comparison is a function of two results and nothing else.

Modal Assurance Criterion of mode i of ``a`` and mode j of ``b`` (vectors of the 2 P global
displacement components):

    MAC_ij = (phi_a,i . phi_b,j)^2 / ((phi_a,i . phi_a,i) (phi_b,j . phi_b,j))

It lies in [0, 1], is 1 for proportional shapes and does not see the sign or scale of a mode.

Repeated (or nearly repeated) frequencies: the modes of a repeated root are any basis of its
eigenspace, so two correct solvers may return different bases and a low MAC between single
vectors. Pairing therefore scores mode j of ``b`` against the *span* of the cluster of nearly
equal frequencies that mode i of ``a`` belongs to (the share of phi_b,j lying in that span),
and symmetrically; for an isolated mode this is the plain MAC. Several 0 Hz rigid-body modes
(one per pinned joint) form such a cluster.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from flexmodes.results import ModalResult

#: A pair whose MAC is below this is flagged as weak (a common threshold in modal testing:
#: above 0.9 two shapes are taken as the same mode).
WEAK_MAC = 0.9

#: Frequencies closer than this (relative to the larger) are treated as one repeated root.
#: It must exceed the solvers' frequency errors (<= 1e-5) by a margin, since within a gap g a
#: perturbation of relative size d rotates the modes by about d / g; 1e-4 keeps that
#: rotation from spoiling the MAC of modes that are merely close.
DEGENERATE_RTOL = 1e-4

#: Tie-break weight that prefers, among equally good pairings, the one that keeps the
#: frequency order; small enough never to outweigh a real MAC difference.
_ORDER_WEIGHT = 1e-9

#: Station positions of two results must agree to this (m, relative to the arm's size).
_POINTS_RTOL = 1e-9


def _vectors(result: ModalResult) -> np.ndarray:
    """Mode shapes as rows of 2 P components, shape (m, 2 P)."""
    return np.asarray(result.shapes, dtype=float).reshape(result.n_modes, -1)


def _check_same_stations(a: ModalResult, b: ModalResult) -> None:
    if a.points.shape != b.points.shape:
        raise ValueError(
            f"results a and b must be sampled at the same stations; a has {len(a.points)} "
            f"stations ({a.case!r}, {a.solver}), b has {len(b.points)} ({b.case!r}, {b.solver})"
        )
    scale = max(float(np.abs(a.points).max(initial=0.0)), 1.0)
    gap = float(np.abs(a.points - b.points).max(initial=0.0))
    if gap > _POINTS_RTOL * scale:
        raise ValueError(
            "results a and b must be sampled at the same stations (the same manipulator in "
            f"the same posture); their station positions differ by up to {gap:.3g} m "
            f"(a: {a.case!r} at {a.angles_deg}, b: {b.case!r} at {b.angles_deg})"
        )


def mac_vectors(phi_a: np.ndarray, phi_b: np.ndarray) -> np.ndarray:
    """MAC matrix of two sets of real mode vectors, docs/FORMULATION.md (M.1).

    Parameters
    ----------
    phi_a : ndarray, shape (m_a, d)
    phi_b : ndarray, shape (m_b, d)

    Returns
    -------
    ndarray, shape (m_a, m_b)
        Values in [0, 1]; a zero vector has MAC 0 with everything.

    Examples
    --------
    >>> import numpy as np
    >>> from validation.compare import mac_vectors
    >>> a = np.array([[1.0, 0.0], [1.0, 1.0]])
    >>> b = np.array([[-2.0, 0.0], [0.0, 1.0]])  # scale and sign do not count
    >>> mac_vectors(a, b)
    array([[1. , 0. ],
           [0.5, 0.5]])
    """
    phi_a = np.asarray(phi_a, dtype=float)
    phi_b = np.asarray(phi_b, dtype=float)
    if phi_a.ndim != 2 or phi_b.ndim != 2 or phi_a.shape[1] != phi_b.shape[1]:
        raise ValueError(
            "phi_a and phi_b must be 2-D with the same number of columns; got shapes "
            f"{phi_a.shape} and {phi_b.shape}"
        )
    cross = phi_a @ phi_b.T
    na = np.einsum("ij,ij->i", phi_a, phi_a)
    nb = np.einsum("ij,ij->i", phi_b, phi_b)
    denom = np.outer(na, nb)
    with np.errstate(divide="ignore", invalid="ignore"):
        mac = np.where(denom > 0, cross**2 / np.where(denom > 0, denom, 1.0), 0.0)
    return np.clip(mac, 0.0, 1.0)


def mac_matrix(a: ModalResult, b: ModalResult) -> np.ndarray:
    """MAC of every mode of ``a`` against every mode of ``b``.

    Parameters
    ----------
    a, b : ModalResult
        Results of the same manipulator in the same posture (same stations).

    Returns
    -------
    ndarray, shape (a.n_modes, b.n_modes)
    """
    _check_same_stations(a, b)
    return mac_vectors(_vectors(a), _vectors(b))


def frequency_clusters(frequencies_hz: np.ndarray, *, rtol: float = DEGENERATE_RTOL) -> np.ndarray:
    """Label runs of nearly equal frequencies.

    Consecutive ascending frequencies f_k, f_k+1 are in one cluster when
    f_k+1 - f_k <= rtol * f_k+1 (exact zeros are all in one cluster).

    Parameters
    ----------
    frequencies_hz : ndarray, shape (m,)
        Ascending.
    rtol : float

    Returns
    -------
    ndarray of int, shape (m,)
        Cluster number of each frequency, 0, 1, 2, ... in order.
    """
    f = np.asarray(frequencies_hz, dtype=float)
    if f.size == 0:
        return np.zeros(0, dtype=int)
    gap = np.diff(f)
    joined = gap <= rtol * np.abs(f[1:])
    return np.concatenate([[0], np.cumsum(~joined)]).astype(int)


def _subspace_share(vectors: np.ndarray, basis_rows: np.ndarray) -> np.ndarray:
    """Share of each vector's squared norm lying in the span of ``basis_rows``
    (docs/FORMULATION.md (M.2)).

    vectors (k, d), basis_rows (r, d) -> (k,), in [0, 1].
    """
    q, _ = np.linalg.qr(basis_rows.T)
    proj = vectors @ q
    norm2 = np.einsum("ij,ij->i", vectors, vectors)
    with np.errstate(divide="ignore", invalid="ignore"):
        share = np.where(norm2 > 0, np.einsum("ij,ij->i", proj, proj) / norm2, 0.0)
    return np.clip(share, 0.0, 1.0)


def cluster_mac(
    phi_a: np.ndarray, clusters_a: np.ndarray, phi_b: np.ndarray, clusters_b: np.ndarray
) -> np.ndarray:
    """MAC that treats clusters of repeated frequencies as subspaces, docs/FORMULATION.md (M.2).

    Entry (i, j) is the larger of the share of phi_b,j in the span of the cluster of mode i
    of ``a`` and the share of phi_a,i in the span of the cluster of mode j of ``b``; for two
    isolated modes it equals the plain MAC.

    Parameters
    ----------
    phi_a : ndarray, shape (m_a, d)
    clusters_a : ndarray of int, shape (m_a,)
        From :func:`frequency_clusters`.
    phi_b : ndarray, shape (m_b, d)
    clusters_b : ndarray of int, shape (m_b,)

    Returns
    -------
    ndarray, shape (m_a, m_b)
    """
    out = mac_vectors(phi_a, phi_b)
    for label in np.unique(clusters_a):
        rows = np.flatnonzero(clusters_a == label)
        if rows.size > 1:
            share = _subspace_share(phi_b, phi_a[rows])
            out[rows, :] = np.maximum(out[rows, :], share[None, :])
    for label in np.unique(clusters_b):
        cols = np.flatnonzero(clusters_b == label)
        if cols.size > 1:
            share = _subspace_share(phi_a, phi_b[cols])
            out[:, cols] = np.maximum(out[:, cols], share[:, None])
    return out


def delta_percent(f_a: np.ndarray, f_b: np.ndarray) -> np.ndarray:
    """Frequency difference Delta% = 100 (f_a - f_b) / f_b, docs/FORMULATION.md (M.3).

    Two exact zeros (rigid-body modes) differ by 0 %; a nonzero f_a against f_b = 0 has no
    relative difference and gives NaN (compare those in Hz).

    Parameters
    ----------
    f_a, f_b : array_like, same shape
        Hz.

    Returns
    -------
    ndarray, same shape
    """
    f_a = np.asarray(f_a, dtype=float)
    f_b = np.asarray(f_b, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        d = 100.0 * (f_a - f_b) / f_b
    d = np.where((f_a == 0.0) & (f_b == 0.0), 0.0, d)
    return np.where((f_b == 0.0) & (f_a != 0.0), np.nan, d)


@dataclass(frozen=True)
class ModePairing:
    """Modes of result ``a`` paired with modes of result ``b``.

    Attributes
    ----------
    index_a, index_b : ndarray of int, shape (p,)
        0-based mode numbers of each pair, ordered by ``index_b``.
    frequency_a_hz, frequency_b_hz : ndarray, shape (p,)
    delta_percent : ndarray, shape (p,)
        100 (f_a - f_b) / f_b of each pair (see :func:`delta_percent`).
    mac : ndarray, shape (p,)
        Plain MAC of each pair's two shapes.
    mac_paired : ndarray, shape (p,)
        The score used for pairing: equal to ``mac`` for isolated modes, the subspace share
        for modes of repeated frequencies (see :func:`cluster_mac`).
    degenerate : ndarray of bool, shape (p,)
        The pair involves a cluster of repeated frequencies.
    weak : ndarray of bool, shape (p,)
        ``mac_paired`` < the weak threshold.
    unpaired_a, unpaired_b : ndarray of int
        0-based modes left without a partner (the two results have different mode counts).
    matrix : ndarray, shape (m_a, m_b)
        The plain MAC matrix.
    """

    index_a: np.ndarray
    index_b: np.ndarray
    frequency_a_hz: np.ndarray
    frequency_b_hz: np.ndarray
    delta_percent: np.ndarray
    mac: np.ndarray
    mac_paired: np.ndarray
    degenerate: np.ndarray
    weak: np.ndarray
    unpaired_a: np.ndarray
    unpaired_b: np.ndarray
    matrix: np.ndarray

    @property
    def n_pairs(self) -> int:
        """Number of pairs p."""
        return len(self.index_a)

    @property
    def in_order(self) -> bool:
        """Whether the pairing is mode k of ``a`` with mode k of ``b`` for every pair."""
        return bool(np.array_equal(self.index_a, self.index_b))

    @property
    def min_mac(self) -> float:
        """Smallest ``mac_paired`` over the pairs (NaN if there are none)."""
        return float(self.mac_paired.min()) if self.n_pairs else math.nan

    @property
    def max_abs_delta_percent(self) -> float:
        """Largest |Delta%| over pairs with a defined relative difference (NaN if none)."""
        d = np.abs(self.delta_percent[np.isfinite(self.delta_percent)])
        return float(d.max()) if d.size else math.nan


def pair_vectors(
    phi_a: np.ndarray,
    f_a: np.ndarray,
    phi_b: np.ndarray,
    f_b: np.ndarray,
    *,
    weak_mac: float = WEAK_MAC,
    degenerate_rtol: float = DEGENERATE_RTOL,
) -> ModePairing:
    """Pair two sets of modes by the largest total MAC (see :func:`pair_modes`).

    Parameters
    ----------
    phi_a : ndarray, shape (m_a, d)
    f_a : ndarray, shape (m_a,)
        Ascending frequencies of ``phi_a``, Hz.
    phi_b : ndarray, shape (m_b, d)
    f_b : ndarray, shape (m_b,)
    weak_mac, degenerate_rtol : float

    Returns
    -------
    ModePairing
    """
    phi_a = np.asarray(phi_a, dtype=float)
    phi_b = np.asarray(phi_b, dtype=float)
    f_a = np.asarray(f_a, dtype=float)
    f_b = np.asarray(f_b, dtype=float)
    if len(f_a) != len(phi_a) or len(f_b) != len(phi_b):
        raise ValueError(
            f"one frequency per mode: f_a has {len(f_a)} for {len(phi_a)} modes, f_b has "
            f"{len(f_b)} for {len(phi_b)} modes"
        )
    ca = frequency_clusters(f_a, rtol=degenerate_rtol)
    cb = frequency_clusters(f_b, rtol=degenerate_rtol)
    plain = mac_vectors(phi_a, phi_b)
    score = cluster_mac(phi_a, ca, phi_b, cb)
    ia, ib = np.arange(len(f_a)), np.arange(len(f_b))
    cost = -score + _ORDER_WEIGHT * np.abs(ia[:, None] - ib[None, :])
    rows, cols = linear_sum_assignment(cost)
    order = np.argsort(cols, kind="stable")
    rows, cols = rows[order], cols[order]
    size_a = np.bincount(ca)[ca] if ca.size else ca
    size_b = np.bincount(cb)[cb] if cb.size else cb
    mac_paired = score[rows, cols]
    return ModePairing(
        index_a=rows.astype(int),
        index_b=cols.astype(int),
        frequency_a_hz=f_a[rows],
        frequency_b_hz=f_b[cols],
        delta_percent=delta_percent(f_a[rows], f_b[cols]),
        mac=plain[rows, cols],
        mac_paired=mac_paired,
        degenerate=(size_a[rows] > 1) | (size_b[cols] > 1),
        weak=mac_paired < weak_mac,
        unpaired_a=np.setdiff1d(ia, rows).astype(int),
        unpaired_b=np.setdiff1d(ib, cols).astype(int),
        matrix=plain,
    )


def pair_modes(
    a: ModalResult,
    b: ModalResult,
    *,
    weak_mac: float = WEAK_MAC,
    degenerate_rtol: float = DEGENERATE_RTOL,
) -> ModePairing:
    """Pair the modes of ``a`` with those of ``b`` by the largest total MAC.

    The assignment maximising the sum of (cluster-aware) MAC over pairs is found with
    :func:`scipy.optimize.linear_sum_assignment`; with different mode counts the surplus
    modes stay unpaired. Among equally good assignments (repeated frequencies) the one that
    keeps the frequency order is taken.

    Parameters
    ----------
    a, b : ModalResult
        Results of the same manipulator in the same posture; ``b`` is the reference of
        Delta% = 100 (f_a - f_b) / f_b.
    weak_mac : float
        Pairs below this MAC are flagged weak (default :data:`WEAK_MAC`).
    degenerate_rtol : float
        Relative gap below which frequencies count as repeated (default
        :data:`DEGENERATE_RTOL`).

    Returns
    -------
    ModePairing

    Examples
    --------
    >>> from flexmodes import Joint, Link, Manipulator, Material, Rectangle
    >>> steel = Material(youngs_modulus=210e9, density=7800.0, poisson_ratio=0.3)
    >>> link = Link(length=1.0, material=steel, section=Rectangle(width=0.02, thickness=0.01))
    >>> arm = Manipulator(name="cantilever", links=(link,), joints=(Joint(),))
    >>> import analytic, fem
    >>> from validation.compare import pair_modes
    >>> pairs = pair_modes(fem.solve(arm, modes=4, elements=8), analytic.solve(arm, modes=4))
    >>> pairs.index_a, pairs.index_b
    (array([0, 1, 2, 3]), array([0, 1, 2, 3]))
    >>> print(" ".join(f"{d:.4f} %" for d in pairs.delta_percent))  # 100 (f_fem - f) / f
    0.0002 % 0.0080 % 0.0607 % 0.2231 %
    >>> bool(pairs.mac.min() > 0.9999)
    True
    """
    _check_same_stations(a, b)
    return pair_vectors(
        _vectors(a),
        a.frequencies_hz,
        _vectors(b),
        b.frequencies_hz,
        weak_mac=weak_mac,
        degenerate_rtol=degenerate_rtol,
    )


def index_delta_percent(a: ModalResult, b: ModalResult) -> np.ndarray:
    """Delta% of the k-th frequency of ``a`` against the k-th of ``b`` (the paper's tables).

    Returns
    -------
    ndarray, shape (min(a.n_modes, b.n_modes),)
    """
    m = min(a.n_modes, b.n_modes)
    return delta_percent(a.frequencies_hz[:m], b.frequencies_hz[:m])
