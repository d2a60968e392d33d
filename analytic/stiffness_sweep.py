"""Natural frequencies against a joint's torsional stiffness (a joint-flexibility sweep).

The companion of :func:`analytic.sweep` (frequencies over postures): the same arm with the
stiffness k_T of one joint, or of several together, set to each value of a grid.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from flexmodes.model import Manipulator


def sweep_stiffness(
    manipulator: Manipulator,
    stiffness: Sequence[float] | np.ndarray,
    *,
    joints: Sequence[int] = (1,),
    theory: str = "timoshenko",
    modes: int = 6,
    method: str = "dynamic-stiffness",
    rtol: float | None = None,
) -> np.ndarray:
    """The ``modes`` lowest natural frequencies for each joint stiffness of a grid.

    Parameters
    ----------
    manipulator : Manipulator
        The arm in its posture; joints not in ``joints`` keep their own stiffness.
    stiffness : array_like, shape (K,)
        k_T of the swept joints, N m/rad, each finite and >= 0 (0 is a pin).
    joints : sequence of int
        1-based joints given each stiffness together (1 is the shoulder).
    theory, modes, method, rtol
        As in :func:`analytic.solve` (``rtol`` None: its default).

    Returns
    -------
    ndarray, shape (K, modes)
        Hz, ascending in each row; a pinned joint's rigid-body mode is 0.0.

    Raises
    ------
    ValueError
        For a stiffness that is not finite and >= 0, or a joint outside 1..n.
    flexmodes.errors.SolverError
        When a root cannot be resolved.

    Examples
    --------
    >>> from flexmodes import Joint, Link, Manipulator, Material, Rectangle
    >>> steel = Material(youngs_modulus=210e9, density=7800.0, poisson_ratio=0.3)
    >>> link = Link(length=1.0, material=steel, section=Rectangle(width=0.02, thickness=0.01))
    >>> arm = Manipulator(name="cantilever", links=(link,), joints=(Joint(),))
    >>> f = sweep_stiffness(arm, [1e1, 1e3, 1e5], modes=2)
    >>> f.shape
    (3, 2)
    >>> bool((f[1:] >= f[:-1]).all())  # a stiffer joint never lowers a frequency
    True
    """
    import analytic

    k = np.asarray(stiffness, dtype=float)
    if k.ndim != 1 or k.size == 0 or not np.all(np.isfinite(k)) or np.any(k < 0):
        raise ValueError(
            "stiffness must be a non-empty 1-D array of finite values >= 0 (N m/rad); got "
            f"{np.asarray(stiffness)!r}"
        )
    joints = tuple(joints)
    bad = [
        j for j in joints if not (isinstance(j, int | np.integer) and 1 <= j <= manipulator.n_links)
    ]
    if not joints or bad:
        raise ValueError(
            f"joints must be joint numbers in 1..{manipulator.n_links}; got {list(joints)!r}"
        )
    kwargs = {} if rtol is None else {"rtol": rtol}
    out = np.empty((k.size, modes))
    for i, value in enumerate(k):
        arm = manipulator
        for j in joints:
            arm = arm.with_joint_stiffness(int(j), float(value))
        found = analytic.natural_modes(arm, theory=theory, modes=modes, method=method, **kwargs)
        out[i] = found.omega[:modes] / (2.0 * math.pi)
    return out
