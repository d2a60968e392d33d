"""analytic.linalg.ldl_inertia: numpy's bundled LAPACK and scipy's give the same factors.

Reference: LAPACK ``dsytrf`` through scipy.linalg.lapack (the wrapper the solver used before
it called numpy's OpenBLAS directly); both run the unblocked Bunch-Kaufman code of the same
LAPACK, so the factors, pivots and the inertia taken from them agree bit for bit.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from scipy.linalg import lapack

from analytic import linalg

#: log |det| from LDL^T against the eigenvalues': both are backward stable, so they differ
#: by at most about sum_i |d lambda_i| / |lambda_i| <= n cond(A) eps = 9 * 9.1e3 * 2.2e-16 =
#: 1.8e-11 on the matrices of test_inertia_is_the_same_through_scipy (largest condition
#: number 9.1e3); measured 4.9e-13. Absolute and relative alike (log |det| is O(1) here).
LOGDET_TOL = 1e-10


def _symmetric_batch(seed: int, m: int, size: int) -> np.ndarray:
    """Random symmetric matrices (m, size, size), half of them with a zero trailing block
    (a bordered block's shape: Bunch-Kaufman then takes 2x2 pivots) and some singular."""
    rng = np.random.default_rng(seed)
    a = rng.standard_normal((m, size, size))
    a = a + np.swapaxes(a, 1, 2)
    tail = size - size // 2  # a trailing zero block of size // 2 rows: still regular
    a[::2, tail:, tail:] = 0.0
    a[1::5, :, 0] = a[1::5, 0, :] = 0.0  # an exactly singular one every fifth
    # rounding leaves the solver's matrices a few ulps from symmetric: LAPACK reads the lower
    # triangle, so the upper one must not matter (noise of 1e-15 above the diagonal)
    noise = np.triu(rng.standard_normal((m, size, size)), 1) * 1e-15
    return a + noise


@pytest.mark.parametrize("size", [1, 2, 3, 7, 15, 70])
def test_numpys_dsytrf_equals_scipys_bitwise(size: int) -> None:
    """Factors and pivots from the ctypes call equal scipy's wrapper bit for bit, at sizes
    below and above LAPACK's block size (64: both take the unblocked code)."""
    if linalg.dsytrf_source() != "numpy":
        pytest.skip("numpy is not built on the scipy-openblas LAPACK here")
    a = _symmetric_batch(size, 40, size)
    factors, piv = linalg._dsytrf_batch(a)
    for i in range(a.shape[0]):
        ldu, ipiv, info = lapack.dsytrf(a[i], lower=1)
        assert info >= 0
        assert np.array_equal(np.tril(factors[i]), np.tril(ldu))
        assert np.array_equal(piv[i], ipiv)


def test_inertia_is_the_same_through_scipy(monkeypatch: pytest.MonkeyPatch) -> None:
    """With numpy's LAPACK unavailable the scipy path serves, with the same inertia and
    log |det|; and the counts agree with the eigenvalues' where those are clear of 0."""
    a = _symmetric_batch(7, 200, 9)
    neg, logabs = linalg.ldl_inertia(a)
    monkeypatch.setattr(linalg, "_numpy_dsytrf", lambda: None)
    assert linalg.dsytrf_source() == "scipy"
    neg_s, logabs_s = linalg.ldl_inertia(a)
    assert np.array_equal(neg, neg_s)
    assert np.array_equal(logabs, logabs_s)
    lam = np.linalg.eigvalsh(a)
    # eigenvalues within 1e-10 of the largest are left out (none of these random ones are,
    # unless exactly singular, whose zero pivot counts as non-negative)
    clear = np.all(np.abs(lam) > 1e-10 * np.abs(lam).max(axis=1, keepdims=True), axis=1)
    assert clear.sum() >= 150
    assert np.array_equal(neg[clear], np.count_nonzero(lam < 0, axis=1)[clear])
    np.testing.assert_allclose(
        logabs[clear], np.log(np.abs(lam[clear])).sum(axis=1), rtol=LOGDET_TOL, atol=LOGDET_TOL
    )


def test_a_blas_without_numpys_lapack_symbol_falls_back_to_scipy(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Only an OpenBLAS that exports the ILP64 ``scipy_dsytrf_64_`` (numpy's wheels) is
    called through ctypes: an MKL, or an OpenBLAS built otherwise, leaves scipy's wrapper."""

    class _NoSymbol:
        def __getitem__(self, name: str) -> None:
            raise AttributeError(name)

    libs = [
        SimpleNamespace(internal_api="mkl", dynlib=None),
        SimpleNamespace(internal_api="openblas", dynlib=_NoSymbol()),
    ]
    linalg._numpy_dsytrf.cache_clear()
    monkeypatch.setattr(linalg, "blas_controller", lambda: SimpleNamespace(lib_controllers=libs))
    try:
        assert linalg.dsytrf_source() == "scipy"
        a = _symmetric_batch(3, 20, 5)
        neg, _ = linalg.ldl_inertia(a)
        regular = np.ones(20, dtype=bool)
        regular[1::5] = False  # exactly singular (zero first row and column)
        lam = np.linalg.eigvalsh(a[regular])
        assert np.array_equal(neg[regular], np.count_nonzero(lam < 0, axis=1))
    finally:
        linalg._numpy_dsytrf.cache_clear()
