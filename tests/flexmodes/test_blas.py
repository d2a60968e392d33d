"""flexmodes.blas: the one BLAS-thread limit of the solvers' callers, the pool and benchmarks."""

from __future__ import annotations

import os

import pytest
from threadpoolctl import threadpool_info

from flexmodes.blas import (
    BLAS_THREAD_VARIABLES,
    blas_threads,
    one_blas_thread,
    one_blas_thread_in_children,
)


def _blas_threads() -> list[int]:
    return [p["num_threads"] for p in threadpool_info() if p["user_api"] == "blas"]


def test_one_blas_thread_limits_this_process_and_restores_it():
    before = _blas_threads()
    if not before:
        pytest.skip("threadpoolctl finds no BLAS in this process")
    with one_blas_thread():
        assert _blas_threads() == [1] * len(before)
    assert _blas_threads() == before


def test_the_children_variables_are_set_within_and_restored_after(monkeypatch):
    # one variable set beforehand (kept), the others absent (removed again)
    for name in BLAS_THREAD_VARIABLES:
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setenv(BLAS_THREAD_VARIABLES[0], "7")
    with one_blas_thread_in_children():
        assert [os.environ[n] for n in BLAS_THREAD_VARIABLES] == ["1"] * 3
    assert os.environ[BLAS_THREAD_VARIABLES[0]] == "7"
    assert all(n not in os.environ for n in BLAS_THREAD_VARIABLES[1:])


def test_the_children_variables_are_restored_after_an_error(monkeypatch):
    for name in BLAS_THREAD_VARIABLES:
        monkeypatch.delenv(name, raising=False)
    with pytest.raises(KeyboardInterrupt), one_blas_thread_in_children():
        raise KeyboardInterrupt
    assert all(n not in os.environ for n in BLAS_THREAD_VARIABLES)


@pytest.mark.parametrize("limit", [0, -1, 1.5, True, "1"])
def test_a_limit_that_is_no_count_of_threads_is_refused(limit):
    with pytest.raises(ValueError, match=r"limit must be an integer >= 1; got"):
        blas_threads(limit)
