"""Tables of the report, built from study data: shown in the report and written as CSV/JSON.

A :class:`Table` is plain data (column names, rows of numbers and strings) with the number
formats used to show it; every table of a report is written to ``data/`` in full precision.
Each study module builds its own tables; this module holds what they share.

Display formats are Python format specs, plus ``"rel"`` for relative differences and error
estimates: round-off is shown as ``< 1e-12`` rather than as data, the rest as ``.2e``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from validation.checks import Check
from validation.compare import ModePairing
from validation.runner import Failure

Cell = float | int | str | None


@dataclass(frozen=True)
class Table:
    """A table of the report.

    Attributes
    ----------
    key : str
        File stem in ``data/`` (``KEY.csv``, ``KEY.json``) and HTML anchor.
    title : str
    columns : tuple of str
    rows : tuple of tuple
        One value per column: float, int, str or None.
    formats : tuple of str
        One format spec per column for display (``".6g"``, ``".2e"``, ``"d"``, ``""``).
    caption : str
        Shown under the title.
    show : bool
        Shown in the report (``False``: written to ``data/`` and linked only).
    """

    key: str
    title: str
    columns: tuple[str, ...]
    rows: tuple[tuple[Cell, ...], ...]
    formats: tuple[str, ...]
    caption: str = ""
    show: bool = True

    def __post_init__(self) -> None:
        if len(self.formats) != len(self.columns):
            raise ValueError(
                f"table {self.key!r}: {len(self.columns)} columns but {len(self.formats)} formats"
            )
        for i, row in enumerate(self.rows):
            if len(row) != len(self.columns):
                raise ValueError(
                    f"table {self.key!r}: row {i} has {len(row)} values, expected "
                    f"{len(self.columns)}"
                )

    def formatted(self) -> list[list[str]]:
        """Rows as display strings."""
        return [
            [format_cell(v, f) for v, f in zip(r, self.formats, strict=True)] for r in self.rows
        ]


#: Relative values below this are round-off of the solvers compared, shown as a bound.
ROUND_OFF = 1e-12

#: Tables with more rows than this are folded (HTML ``<details>``) below their first rows.
FOLD_ROWS = 30


def format_cell(value: Cell, spec: str) -> str:
    """Display text of one value: NaN and None as an en dash, infinities in words, relative
    values (``spec == "rel"``) below :data:`ROUND_OFF` as ``< 1e-12``."""
    if value is None:
        return "–"
    if isinstance(value, str):
        return value
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float | np.floating):
        v = float(value)
        if math.isnan(v):
            return "–"
        if math.isinf(v):
            return "below range" if v < 0 else "above range"
        if spec == "rel":
            return f"< {ROUND_OFF:.0e}" if abs(v) < ROUND_OFF else format(v, ".2e")
        return format(v, spec or ".6g")
    return format(value, spec or "d")


def cell(x: float | np.floating) -> float:
    """A numpy number as a plain float cell."""
    return float(x)


def paired_on_reference(pairing: ModePairing | None, modes: int) -> tuple[np.ndarray, ...]:
    """Per reference (``b``) mode: relative difference, MAC and partner (NaN if unpaired).

    Returns
    -------
    rel, mac, partner : ndarray, shape (modes,)
        (f_a - f_b) / f_b, plain MAC, 1-based mode of ``a``.
    """
    rel = np.full(modes, np.nan)
    mac = np.full(modes, np.nan)
    partner = np.full(modes, np.nan)
    if pairing is not None:
        keep = pairing.index_b < modes
        ib = pairing.index_b[keep]
        rel[ib] = pairing.delta_percent[keep] / 100.0
        mac[ib] = pairing.mac_paired[keep]
        partner[ib] = pairing.index_a[keep] + 1
    return rel, mac, partner


def summary_table(checks: Sequence[Check]) -> Table:
    """The report's opening table: every cross-check and its verdict."""
    rows = tuple(
        (
            c.study,
            c.name,
            c.quantity,
            f"{c.sense} {format(c.tolerance, c.value_format)}",
            c.value,
            c.worst_case,
            c.compared,
            "pass" if c.passed else "FAIL",
        )
        for c in checks
    )
    return Table(
        key="summary",
        title="Summary of the cross-checks",
        columns=(
            "study",
            "check",
            "quantity",
            "tolerance",
            "worst value",
            "worst case",
            "values compared",
            "result",
        ),
        rows=rows,
        formats=("", "", "", "", ".3g", "", "d", ""),
    )


def failures_table(failures: Sequence[Failure]) -> Table:
    """Every solve that failed, with the solver's message."""
    return Table(
        key="failures",
        title="Failed solves",
        columns=("solver", "theory", "elements/link", "case", "posture", "kind", "message"),
        rows=tuple(
            (
                f.task.solver,
                f.task.theory,
                f.task.elements,
                f.task.manipulator.name,
                ",".join(f"{a:g}" for a in f.task.manipulator.angles_deg[1:]),
                f.kind,
                f.message,
            )
            for f in failures
        ),
        formats=("", "", "g", "", "", "", ""),
    )
