"""The fem and exudyn outputs are those stored before the analytic/ restructure, bit for bit.

Frequencies, sampled mode shapes and the stated accuracy of every bundled case (every theory,
two postures) and of 20 seeded random arms, from the project's elements at their default mesh
and from the exudyn model at 6 elements a link, against ``tests/data/stored_outputs.npz``
(made by ``tests/stored_outputs.py``). A deliberate numerical change re-records the solver it
changes, from the repository's root::

    .venv/bin/python tests/stored_outputs.py --record --only fem
    .venv/bin/python tests/stored_outputs.py --record --only exudyn

and says in its commit why the numbers moved.
"""

from __future__ import annotations

import pytest
import stored_outputs

#: Bitwise: both solvers are deterministic on one machine (fixed meshes, fixed operation
#: order; a second run on the recording machine agreed bit for bit), so a move changes no bit.
BITWISE = 0.0


@pytest.mark.slow
@pytest.mark.parametrize("solver", ["fem", "exudyn"])
def test_discretised_outputs_unchanged(solver: str) -> None:
    found = stored_outputs.differences(solver, rtol=BITWISE)
    assert not found, f"{len(found)} outputs changed:\n" + "\n".join(found[:10])
