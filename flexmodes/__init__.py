"""flexmodes: natural frequencies and mode shapes of planar multi-link flexible manipulators.

The shared vocabulary of the project: the manipulator model (:mod:`flexmodes.model`), case
files (:mod:`flexmodes.cases`) and the plausibility of their values
(:mod:`flexmodes.plausibility`), the one result type (:mod:`flexmodes.results`), the solver
registry (:mod:`flexmodes.solvers`) and its memory budget (:mod:`flexmodes.budget`), and the
command line (:mod:`flexmodes.cli`).
"""

from flexmodes.cases import LoadedCase, load_case, loads_case, parse_case, read_case
from flexmodes.errors import (
    AccuracyWarning,
    BudgetError,
    CaseError,
    OptionError,
    PlausibilityWarning,
    SolverError,
)
from flexmodes.model import (
    STATIONS_PER_LINK,
    THEORIES,
    Box,
    Circle,
    Custom,
    Joint,
    Link,
    Manipulator,
    Material,
    Rectangle,
    Tube,
    stations,
)
from flexmodes.results import Accuracy, ModalResult, make_result

__version__ = "0.1.0"

__all__ = [
    "STATIONS_PER_LINK",
    "THEORIES",
    "Accuracy",
    "AccuracyWarning",
    "Box",
    "BudgetError",
    "CaseError",
    "Circle",
    "Custom",
    "Joint",
    "Link",
    "LoadedCase",
    "Manipulator",
    "Material",
    "ModalResult",
    "OptionError",
    "PlausibilityWarning",
    "Rectangle",
    "SolverError",
    "Tube",
    "__version__",
    "load_case",
    "loads_case",
    "make_result",
    "parse_case",
    "read_case",
    "stations",
]
