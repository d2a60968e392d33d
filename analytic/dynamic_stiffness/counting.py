"""Wittrick-Williams counting: how many natural frequencies lie below a trial frequency.

Wittrick & Williams (Q. J. Mech. Appl. Math. 24 (1971) 263): for a structure described by its
exact dynamic stiffness matrix K(omega) on the nodal DOFs, the number of natural frequencies
strictly below omega is

    J(omega) = J0(omega) + s{K(omega)},

where s{K} is the number of negative eigenvalues of K (its inertia, here read off an LDL^T
factorisation with Bunch-Kaufman pivoting, LAPACK ``dsytrf``, by Sylvester's law) and J0 sums,
over the members, the natural frequencies below omega of each member with all its end DOFs
clamped. Joint springs and lumped bodies act on nodal DOFs only and add no J0 term. Any
nonsingular linear change of the nodal coordinates is a congruence of K and leaves s{K}
unchanged (the solver uses deformation coordinates, :mod:`analytic.dynamic_stiffness.dofs`); members
near a pole of their K are kept in bordered form, whose inertia is s{K} plus a known shift
(:func:`bordered`).

Clamped-clamped member counts (each summed over the axial and the bending motion):

- axial bar: floor(omega L / (pi c)), c = sqrt(E / rho) (none for an inextensible link);
- Euler-Bernoulli beam: i - (1 - (-1)^i sgn(1 - cosh b cos b)) / 2, b = L (omega^2 rho S /
  (E I))^(1/4), i = floor(b / pi) (Williams & Wittrick 1970), with sgn(1 - cosh b cos b)
  evaluated as sgn(1 / cosh b - cos b) so that it never overflows;
- Timoshenko beam: J_pp - s{K_rr}. Applying the theorem to the member alone, pinned at both
  ends (translations fixed, end rotations free), J_pp = J_cc + s{K_rr} with K_rr the 2x2
  end-rotation block of its bending dynamic stiffness. The pinned-pinned frequencies are
  closed form: V = sin(j pi x / L), Psi = cos(j pi x / L) give for each j >= 1 two
  frequencies, on the branch whose wavenumber at omega is k_a = sqrt(-mu_-) and, above the
  cut-off omega_c, on the branch with k_b = sqrt(-mu_+); j = 0 gives the thickness-shear mode
  V = 0, Psi = const at omega_c itself. So J_pp = floor(k_a L / pi) + [omega > omega_c]
  (1 + floor(k_b L / pi)).

Each formula is checked in tests/analytic/test_wittrick_williams.py against brute-force counts
of the clamped-clamped member.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import TypeVar

import numpy as np

from analytic.member.basis import basis_states
from analytic.member.constants import MemberTable
from flexmodes.formulas import bending_wavenumbers

#: A frequency within this relative distance of a jump of a member's clamped-clamped count
#: (a clamped-clamped or, for Timoshenko, a pinned-pinned member frequency, or the cut-off)
#: is on the jump to rounding: the closed-form count and the computed stiffness, whose sign
#: the rest of J comes from, need not jump at the same floating-point number.
ON_JUMP_RTOL = 8.0 * np.finfo(float).eps


#: Such a frequency is counted this much (relative) below, where both have jumped or neither:
#: J counts the natural frequencies strictly below omega, so the value just below is its value.
OFF_JUMP_RTOL = 64.0 * np.finfo(float).eps


def off_count_jumps(table: MemberTable, omega: np.ndarray) -> np.ndarray:
    """``omega`` (m,), with each frequency on a jump of some member's count moved
    :data:`OFF_JUMP_RTOL` below it, for the Wittrick-Williams count.

    Formulation: docs/FORMULATION.md (W.2, W.3, W.4).

    The jumps come from the closed forms of :func:`member_counts`: omega L / (pi c) an
    integer (axial); cos b cosh b = 1 (Euler-Bernoulli); k_a L / pi or k_b L / pi an integer,
    or omega = omega_c (Timoshenko).
    """
    omega = np.asarray(omega, dtype=float)
    w = omega[:, None]
    tol = ON_JUMP_RTOL
    on = np.zeros(omega.shape, dtype=bool)

    def near_integer(x: np.ndarray) -> np.ndarray:
        k = np.rint(x)
        return np.any((k >= 1) & (np.abs(x - k) <= tol * np.maximum(x, 1.0)), axis=1)

    if not table.axially_rigid:
        on |= near_integer(w * table.L / (math.pi * table.wave_speed))
    if table.timoshenko:
        mu_plus, mu_minus, _, _ = bending_wavenumbers(
            w**2, table.EI, table.rhoS, table.rhoI, table.kGS, timoshenko=True
        )
        ka = np.sqrt(np.maximum(-mu_minus, 0.0)) * table.L / math.pi
        kb = np.sqrt(np.maximum(-mu_plus, 0.0)) * table.L / math.pi
        on |= near_integer(ka) | near_integer(kb)
        on |= np.any(np.abs(w / table.cutoff_omega[None, :] - 1.0) <= tol, axis=1)
    else:
        b = table.L * np.sqrt(np.sqrt(w**2 * table.rhoS / table.EI))
        e = np.exp(-b)
        # 1 / cosh b - cos b vanishes at the jumps; b carries a rounding of eps b
        g = 2.0 * e / (1.0 + e * e) - np.cos(b)
        on |= np.any((b > math.pi) & (np.abs(g) <= 4.0 * tol * np.maximum(b, 1.0)), axis=1)
    return np.where(on, omega * (1.0 - OFF_JUMP_RTOL), omega)


def member_counts(
    table: MemberTable,
    omega: np.ndarray,
    bending: np.ndarray,
    wn=None,
    bending_rel: np.ndarray | None = None,
) -> np.ndarray:
    """Clamped-clamped natural frequencies of every member below omega, (m, n, 2) int.

    Formulation: docs/FORMULATION.md (W.2, W.3, W.4).

    Column 0 counts the axial ones, column 1 the bending ones (formulas in
    :mod:`analytic.dynamic_stiffness.counting`). ``bending`` is the bending dynamic stiffness on
    (V0, Psi0, VL, PsiL) at omega, shape (m, n, 4, 4) (its end-rotation block serves the
    Timoshenko count); ``bending_rel`` the same on the deformation coordinates (V0, Psi0, b,
    r) (the ``local_rel`` bending block of :class:`MemberEval`), used for the members that
    shear dominates; ``wn`` the wavenumbers (mu_+, mu_-) of
    :func:`analytic.member.basis.basis_states`, each (m, n), recomputed when not given.

    The Timoshenko count needs s{K_rr}, the inertia of the member's end-rotation stiffness
    with both ends held (V0 = VL = 0). On (Psi0, PsiL) its determinant is a difference of
    nearly equal products where shear dominates (entries E I (4 + phi) / (L (1 + phi)) and
    E I (2 - phi) / (L (1 + phi)), phi = 12 E I / (k G S L^2): the determinant is 12 / phi of
    their products, lost to rounding on a link far shorter than its depth, whose count then
    came out -1 and hid a natural frequency). Where phi > SHEAR_DOMINATED the same inertia is
    read off the congruent matrix on (b, r), Psi0 = -b / L, PsiL = r - b / L, whose entries
    come from the deformation-coordinate stiffness without that cancellation (on slender
    members at high frequency that form cancels instead, so the nodal one serves them).
    """
    m = omega.size
    w = omega[:, None]
    out = np.zeros((m, table.n, 2), dtype=int)
    if not table.axially_rigid:
        kappa = w * table.L / table.wave_speed
        out[..., 0] = np.floor(kappa / math.pi).astype(int)
    if table.timoshenko:
        if wn is None:
            bs = basis_states(table, omega)
            wn = (bs.mu_plus, bs.mu_minus)
        mu_p, mu_m = wn[0], wn[1]
        ka = np.sqrt(np.maximum(-mu_m, 0.0))
        kb = np.sqrt(np.maximum(-mu_p, 0.0))
        above = w > table.cutoff_omega[None, :]
        pinned = np.floor(ka * table.L / math.pi) + np.where(
            above, 1.0 + np.floor(kb * table.L / math.pi), 0.0
        )
        a11, a22, a12 = bending[..., 1, 1], bending[..., 3, 3], bending[..., 1, 3]
        if bending_rel is not None:
            phi = np.real(12.0 * table.EI / (table.kGS * table.L**2))  # (a complex modulus)
            shear = np.broadcast_to(phi > SHEAR_DOMINATED, a11.shape)
            br, inv_l = bending_rel, 1.0 / table.L
            b11 = br[..., 2, 2] - 2.0 * inv_l * br[..., 1, 2] + inv_l**2 * br[..., 1, 1]
            b12 = br[..., 2, 3] - inv_l * br[..., 1, 3]
            a11 = np.where(shear, b11, a11)
            a12 = np.where(shear, b12, a12)
            a22 = np.where(shear, br[..., 3, 3], a22)
        det = a11 * a22 - a12**2
        s_rr = np.where(det < 0, 1, np.where(a11 + a22 < 0, 2, 0))
        out[..., 1] = pinned.astype(int) - s_rr
    else:
        b = table.L * np.sqrt(np.sqrt(w**2 * table.rhoS / table.EI))
        i = np.floor(b / math.pi)
        # 1 - cosh b cos b has the sign of 1 / cosh b - cos b; 1 / cosh b without overflow
        e = np.exp(-b)
        sgn = np.sign(2.0 * e / (1.0 + e * e) - np.cos(b))
        parity = 1.0 - 2.0 * (i % 2)
        j = i - 0.5 * (1.0 - parity * sgn)
        # below b = pi (i = 0) no clamped-clamped root (the first is b = 4.730), and the sign
        # would be lost to cancellation as b -> 0
        out[..., 1] = np.where(i == 0, 0, j).astype(int)
    return out


#: phi = 12 E I / (k G S L^2) above which a Timoshenko member's end-rotation inertia is read
#: on its deformation coordinates (:func:`member_counts`); below it the nodal determinant
#: keeps at least 12 / phi of its terms.
SHEAR_DOMINATED = 12.0


@dataclass(frozen=True)
class Determinant:
    """f = det B / prod det D_p at a batch of m trial frequencies (B the assembled matrix with
    the chosen member blocks in bordered form, D_p their end matrices): what the root
    refinement needs.

    Attributes
    ----------
    sign, logabs : ndarray, shape (m,)
        f = sign exp(logabs), up to a positive constant; it changes sign at roots only, not
        at the bordered blocks' poles.
    sign_k : ndarray, shape (m,)
        The sign (-1)^s of det K.
    near : ndarray of bool, shape (m, n, 2)
        The member blocks (axial, bending) near a pole of their stiffness.
    """

    sign: np.ndarray
    logabs: np.ndarray
    sign_k: np.ndarray
    near: np.ndarray


@dataclass(frozen=True)
class Count(Determinant):
    """The Wittrick-Williams count J = J0 + s{K} at a batch of m trial frequencies, with the
    determinant of :class:`Determinant`.

    Attributes
    ----------
    j, j0, s : ndarray of int, shape (m,)
        J, J0 (the clamped-clamped member frequencies below omega) and s{K} (negative
        eigenvalues of K).
    members : ndarray of int, shape (m, n, 2)
        Each member's clamped-clamped counts (axial, bending).
    mask : ndarray of bool, shape (m, n, 2)
        The member blocks kept in bordered form.
    """

    j: np.ndarray
    j0: np.ndarray
    s: np.ndarray
    members: np.ndarray
    mask: np.ndarray


# a Determinant or a Count
_Batch = TypeVar("_Batch", bound=Determinant)


def concatenated(parts: list[_Batch]) -> _Batch:
    """One :class:`Determinant` or :class:`Count` of several batches, in order."""
    first = parts[0]
    return type(first)(
        **{f.name: np.concatenate([getattr(p, f.name) for p in parts]) for f in fields(first)}
    )


def make_count(
    counts: np.ndarray,
    near: np.ndarray,
    use: np.ndarray,
    s: np.ndarray,
    sign: np.ndarray,
    logabs: np.ndarray,
) -> Count:
    """The :class:`Count` from the members' clamped-clamped ``counts`` (m, n, 2), the blocks
    ``near`` a pole and those bordered (``use``), the inertia ``s`` and f = ``sign``
    exp(``logabs``), each (m,).

    Formulation: docs/FORMULATION.md (W.1).
    """
    j0 = counts.sum(axis=(1, 2))
    return Count(
        sign=sign,
        logabs=logabs,
        sign_k=np.where(s % 2 == 0, 1.0, -1.0),
        near=near,
        j=j0 + s,
        j0=j0,
        s=s,
        members=counts,
        mask=use,
    )
