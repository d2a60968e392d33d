"""The project's own planar beam finite elements: sparse, vectorised, fourth-order accurate.

Public entry points:

- :func:`solve` (manipulator, theory, modes, elements) -> :class:`~flexmodes.results.ModalResult`,
  with its accuracy statement (:mod:`fem.modal`)
- :func:`assemble` -> :class:`FemModel` (sparse K and M, DOF maps; :mod:`fem.assembly`)
- :func:`eigen` (model, modes) -> :class:`EigenSolution` (:mod:`fem.spectrum`)
- :func:`default_mesh` and the elements' error law (:mod:`fem.mesh`)
- :func:`memory_estimate` (manipulator, theory, modes, elements) -> estimated peak bytes
- :func:`time_estimate` (manipulator, theory, modes, elements) -> estimated seconds

This package never imports ``analytic`` (the exact solver it is checked against), and imports
exudyn only in :mod:`fem.exudyn_model`.
"""

from fem.assembly import FemModel, LinkMesh, assemble
from fem.elements import ElementMatrices, element_matrices
from fem.mesh import ERROR_CONSTANT, default_mesh
from fem.modal import (
    PROMISED_RTOL,
    axial_energy_fraction,
    local_displacements,
    memory_estimate,
    solve,
    time_estimate,
)
from fem.spectrum import EigenSolution, eigen

__all__ = [
    "ERROR_CONSTANT",
    "PROMISED_RTOL",
    "EigenSolution",
    "ElementMatrices",
    "FemModel",
    "LinkMesh",
    "assemble",
    "axial_energy_fraction",
    "default_mesh",
    "eigen",
    "element_matrices",
    "local_displacements",
    "memory_estimate",
    "solve",
    "time_estimate",
]
