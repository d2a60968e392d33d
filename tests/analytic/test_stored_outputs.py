"""The exact solver's outputs are those stored before the analytic/ restructure, bit for bit.

Frequencies, sampled mode shapes and the stated accuracy of every bundled case (every theory,
two postures) and of 20 seeded random arms, by both exact methods, against
``tests/data/stored_outputs.npz`` (made by ``tests/stored_outputs.py``). A change meant only
to move code must leave every bit; a deliberate numerical change (a faster engine, a fix of
the paper method) re-records the method it changes, from the repository's root::

    .venv/bin/python tests/stored_outputs.py --record --only dynamic-stiffness
    .venv/bin/python tests/stored_outputs.py --record --only paper

and says in its commit why the numbers moved.
"""

from __future__ import annotations

import pytest
import stored_outputs

#: Bitwise: the exact methods run the same floating-point operations in the same order on
#: one BLAS thread whatever module holds them, so a move changes no bit.
BITWISE = 0.0


@pytest.mark.slow
@pytest.mark.parametrize("method", ["dynamic-stiffness", "paper"])
def test_exact_outputs_unchanged(method: str) -> None:
    found = stored_outputs.differences(method, rtol=BITWISE)
    assert not found, f"{len(found)} outputs changed:\n" + "\n".join(found[:10])
