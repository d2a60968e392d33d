"""fem's and exudyn's fixed costs and fem's cost exponent, against an older tree, interleaved.

The targets: ``fem.solve`` of the three-link arm (cases/three_link_industrial.toml at
theta = (45, 90) deg, Timoshenko, 10 modes) at 22 elements a link in at most 5 ms;
``fem.exudyn_model.solve`` at 29 elements a link twice as fast as the older tree, both
theories; fem's cost exponent at most 1.1 above 1e4 DOFs. Times are medians after warm-up
calls, on one BLAS thread.

Two kinds of call are timed. *Repeated*: the same request again and again, what the targets
name ("median warm"); fem and exudyn then answer their error estimate's comparison mesh from
a cache (a pure function of the request: :func:`fem.modal._coarse_eigenvalues`,
``fem.exudyn_model._second_eigenvalues``). *Distinct*: every call a posture of its own
(theta_2 = 45 deg plus a thousandth of a degree a call), so that no cache answers: the cost of
a new arm, as in a posture map.

Before and after. Each source tree (this one, and with ``before`` a ``git archive`` of an
older commit) runs in a child process of its own: ``python -c`` with the tree first on
``sys.path``, one BLAS thread, which serves timing requests on its standard input. The parent
asks the children in turn, round after round (before, after, before, after, ...), so that a
slow spell of the shared machine meets both; the ratio is taken round by round.

Run on its own: ``python -m benchmarks.before_after [--before DIR] [--rounds N]``; in the suite
it is the section ``before_after``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from benchmarks.timing import Timing, fit_exponent, ratio
from benchmarks.workloads import ROOT
from flexmodes.blas import BLAS_THREAD_VARIABLES

#: The issue's targets.
TARGETS = {"fem_ms": 5.0, "exudyn_speed_up": 2.0, "fem_exponent": 1.1}

#: The commit the targets compare with.
BEFORE_COMMIT = "810bc59"

#: A posture's step between distinct calls, deg: small enough that the cost is the same
#: arm's, large enough that no cache keyed on the arm answers.
POSTURE_STEP_DEG = 1e-3


@dataclass(frozen=True)
class BeforeAfterConfig:
    """What the section times.

    Attributes
    ----------
    before : str or None
        A source tree of the older commit; None times this tree only.
    rounds : int
        Timed rounds (one call of each tree a round) of each fixed-cost workload.
    warmup : int
        Untimed rounds before them.
    fem_elements, exudyn_elements : int
        Elements a link of the fixed-cost workloads.
    exudyn_theories : tuple of str
    exponent_dofs : tuple of float
        DOF counts of fem's exponent (the mesh with the closest count), repeated calls.
    exponent_rounds : int
        Timed rounds at each of them (after one untimed round).
    exponent_fit_from : float
    """

    before: str | None = None
    rounds: int = 15
    warmup: int = 2
    fem_elements: int = 22
    exudyn_elements: int = 29
    exudyn_theories: tuple[str, ...] = ("timoshenko", "euler-bernoulli")
    exponent_dofs: tuple[float, ...] = (1e4, 3e4, 1e5, 3e5, 1e6)
    exponent_rounds: int = 3
    exponent_fit_from: float = 1e4


#: The child: serves one JSON request a line ({"solver", "theory", "modes", "elements",
#: "angles"}) with one line {"s": wall seconds of the solve, "f": frequencies in Hz}.
_CHILD = r"""
import json, sys, time, warnings
tree = sys.argv[1]
sys.path.insert(0, tree)
warnings.simplefilter("ignore")
import fem
print(json.dumps({"fem": fem.__file__}), flush=True)
from fem import exudyn_model
from flexmodes.cases import load_case
arm = load_case(tree + "/cases/three_link_industrial.toml")
for line in sys.stdin:
    req = json.loads(line)
    solve = fem.solve if req["solver"] == "fem" else exudyn_model.solve
    case = arm.with_angles(req["angles"])
    t0 = time.perf_counter()
    res = solve(case, theory=req["theory"], modes=req["modes"], elements=req["elements"])
    s = time.perf_counter() - t0
    print(json.dumps({"s": s, "f": res.frequencies_hz.tolist()}), flush=True)
"""


class _Child:
    """A child process timing solves with the packages of ``tree``."""

    def __init__(self, tree: Path) -> None:
        env = dict(os.environ)
        env.update({name: "1" for name in BLAS_THREAD_VARIABLES})
        self.tree = tree
        self.process = subprocess.Popen(
            [sys.executable, "-c", _CHILD, str(tree)],
            cwd=tree,
            env=env,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
        )
        found = Path(self._read()["fem"]).resolve().parent.parent
        if found != tree.resolve():
            self.close()
            raise RuntimeError(f"the tree {tree} imports fem from {found}")

    def _read(self) -> dict[str, Any]:
        assert self.process.stdout is not None
        line = self.process.stdout.readline()
        if not line:
            raise RuntimeError(f"the timing child of {self.tree} ended (see its stderr)")
        return json.loads(line)

    def solve(self, request: dict[str, Any]) -> dict[str, Any]:
        """One timed solve: ``{"s": seconds, "f": frequencies}``."""
        assert self.process.stdin is not None
        self.process.stdin.write(json.dumps(request) + "\n")
        self.process.stdin.flush()
        return self._read()

    def close(self) -> None:
        """End the child (its input closed, it leaves its loop)."""
        if self.process.stdin is not None:
            self.process.stdin.close()
        self.process.wait(timeout=60)


def _request(
    solver: str, theory: str, elements: int, *, call: int | None, modes: int = 10
) -> dict[str, Any]:
    """A solve of the three-link arm; ``call`` None is the file's test posture (45, 90) deg,
    an integer the distinct posture of that call."""
    step = 0.0 if call is None else POSTURE_STEP_DEG * (call + 1)
    return {
        "solver": solver,
        "theory": theory,
        "modes": modes,
        "elements": elements,
        "angles": [45.0 + step, 90.0],
    }


def _interleaved(
    children: dict[str, _Child],
    make: Any,
    *,
    rounds: int,
    warmup: int,
    distinct: bool,
) -> dict[str, Any]:
    """Rounds of one call of each child, ``make(call)`` the request of a call."""
    samples: dict[str, list[float]] = {name: [] for name in children}
    frequencies: dict[str, list[float]] = {}
    for k in range(warmup + rounds):
        for name, child in children.items():
            out = child.solve(make(k if distinct else None))
            if k >= warmup:
                samples[name].append(out["s"])
            frequencies[name] = out["f"]
    timings = {name: Timing.of(s) for name, s in samples.items()}
    result: dict[str, Any] = {name: t.to_dict() for name, t in timings.items()}
    if "before" in timings:
        result["speed_up"] = ratio(timings["before"], timings["after"]).to_dict()
        f_b, f_a = frequencies["before"], frequencies["after"]
        result["max_relative_difference"] = max(
            abs(a / b - 1.0) if b else abs(a) for a, b in zip(f_a, f_b, strict=True)
        )
    return result


def _fem_elements(dofs: float) -> int:
    from benchmarks.scaling import fem_elements_for

    return fem_elements_for(dofs, theory="timoshenko", posture=(45.0, 90.0))


def measure(config: BeforeAfterConfig) -> dict[str, Any]:
    """Time the workloads of ``config`` in both trees, interleaved."""
    trees = {"after": ROOT}
    if config.before:
        trees = {"before": Path(config.before).resolve(), "after": ROOT}
    children: dict[str, _Child] = {}
    try:
        for name, tree in trees.items():
            children[name] = _Child(tree)
        out: dict[str, Any] = {
            "before": config.before,
            "before_commit": BEFORE_COMMIT if config.before else None,
            "rounds": config.rounds,
            "warmup": config.warmup,
            "targets": TARGETS,
            "fem": {},
            "exudyn": {},
        }
        for kind in ("repeated", "distinct"):
            out["fem"][kind] = _interleaved(
                children,
                lambda call: _request("fem", "timoshenko", config.fem_elements, call=call),
                rounds=config.rounds,
                warmup=config.warmup,
                distinct=kind == "distinct",
            )
        out["fem"]["elements"] = config.fem_elements
        for theory in config.exudyn_theories:
            out["exudyn"][theory] = {"elements": config.exudyn_elements}
            for kind in ("repeated", "distinct"):
                out["exudyn"][theory][kind] = _interleaved(
                    children,
                    lambda call, theory=theory: _request(
                        "exudyn", theory, config.exudyn_elements, call=call
                    ),
                    rounds=config.rounds,
                    warmup=config.warmup,
                    distinct=kind == "distinct",
                )
        rows = []
        for dofs in config.exponent_dofs:
            n = _fem_elements(dofs)
            timed = _interleaved(
                children,
                lambda call, n=n: _request("fem", "timoshenko", n, call=call),
                rounds=config.exponent_rounds,
                warmup=1,
                distinct=False,
            )
            rows.append({"dofs_target": dofs, "elements": n, **timed})
        out["exponent"] = {"rows": rows, "fit_from": config.exponent_fit_from}
        for name in trees:
            x = [r["dofs_target"] for r in rows if r["dofs_target"] >= config.exponent_fit_from]
            t = [r[name]["median_s"] for r in rows if r["dofs_target"] >= config.exponent_fit_from]
            out["exponent"][name] = fit_exponent(x, t) if len(x) >= 2 else None
    finally:
        for child in children.values():
            child.close()
    return out


def _ms(seconds: float) -> str:
    return f"{1e3 * seconds:.3g} ms"


def summary_rows(ba: dict[str, Any]) -> list[tuple[str, str, str, str]]:
    """(quantity, measured, target, met?) rows for the suite's headline table."""
    rows = []
    compared = ba.get("before_commit")
    f = ba["fem"]
    for kind in ("repeated", "distinct"):
        r = f[kind]
        measured = _ms(r["after"]["median_s"])
        if compared:
            measured += (
                f" (before {_ms(r['before']['median_s'])}, {r['speed_up']['median']:.2f}x faster)"
            )
        target_ms = ba["targets"]["fem_ms"]
        rows.append(
            (
                f"fem, {f['elements']} el/link, three-link arm, 10 modes, {kind} calls",
                measured,
                f"<= {target_ms:g} ms" if kind == "repeated" else "(to report)",
                (
                    ("yes" if r["after"]["median_s"] <= target_ms * 1e-3 else "NO")
                    if kind == "repeated"
                    else "-"
                ),
            )
        )
    for theory, e in ba["exudyn"].items():
        for kind in ("repeated", "distinct"):
            r = e[kind]
            after = _ms(r["after"]["median_s"])
            if compared:
                up = r["speed_up"]["median"]
                measured = f"{up:.2f}x ({_ms(r['before']['median_s'])} -> {after})"
                met = (
                    ("yes" if up >= ba["targets"]["exudyn_speed_up"] else "NO")
                    if (kind == "repeated")
                    else "-"
                )
            else:
                measured, met = f"{after} (no before tree)", "-"
            rows.append(
                (
                    f"exudyn, {e['elements']} el/link, {theory}, {kind} calls: times faster "
                    f"than {compared or 'before'}",
                    measured,
                    f">= {ba['targets']['exudyn_speed_up']:g}x" if kind == "repeated" else "-",
                    met,
                )
            )
    ex = ba["exponent"]
    after = ex.get("after")
    measured = "-" if after is None else f"{after:.3g}"
    if compared and ex.get("before") is not None:
        measured += f" (before {ex['before']:.3g})"
    rows.append(
        (
            f"fem vs DOFs, repeated calls: exponent >= {ex['fit_from']:.0e} DOFs",
            measured,
            f"<= {ba['targets']['fem_exponent']:g}",
            "-" if after is None else ("yes" if after <= ba["targets"]["fem_exponent"] else "NO"),
        )
    )
    return rows


def table(ba: dict[str, Any]) -> str:
    """A Markdown table of every timing: medians [min - max] of each tree, the speed-up."""
    trees = [t for t in ("before", "after") if t in ba["fem"]["repeated"]]
    lines = [
        "| workload | calls | " + " | ".join(trees) + " | times faster | max rel. diff |",
        "| --- | --- | " + " | ".join("---" for _ in trees) + " | --- | --- |",
    ]

    def row(label: str, kind: str, r: dict[str, Any]) -> str:
        cells = [
            f"{_ms(r[t]['median_s'])} [{_ms(r[t]['min_s'])} - {_ms(r[t]['max_s'])}]" for t in trees
        ]
        up = f"{r['speed_up']['median']:.2f}" if "speed_up" in r else "-"
        diff = f"{r['max_relative_difference']:.1e}" if "max_relative_difference" in r else "-"
        return f"| {label} | {kind} | " + " | ".join(cells) + f" | {up} | {diff} |"

    f = ba["fem"]
    for kind in ("repeated", "distinct"):
        lines.append(row(f"fem, {f['elements']} el/link, timoshenko", kind, f[kind]))
    for theory, e in ba["exudyn"].items():
        for kind in ("repeated", "distinct"):
            lines.append(row(f"exudyn, {e['elements']} el/link, {theory}", kind, e[kind]))
    for r in ba["exponent"]["rows"]:
        label = f"fem, {r['elements']} el/link ({r['dofs_target']:.0e} DOFs)"
        lines.append(row(label, "repeated", r))
    return "\n".join(lines)


def markdown(ba: dict[str, Any]) -> list[str]:
    """The section of the report."""
    compared = (
        f"the source tree of commit {ba['before_commit']} (before) and this one (after), "
        "interleaved call by call in two child processes"
        if ba.get("before_commit")
        else "this tree only (no before tree given)"
    )
    ex = ba["exponent"]
    fits = ", ".join(
        f"{name} {ex[name]:.3g}" for name in ("before", "after") if ex.get(name) is not None
    )
    return [
        "## fem and exudyn: fixed costs, before and after",
        "",
        f"The three-link arm at (45, 90) deg, 10 modes, one BLAS thread: {compared}; medians "
        f"of {ba['rounds']} rounds after {ba['warmup']} untimed ones. Repeated calls solve the "
        "same arm each time (the comparison meshes of the error estimates then come from "
        "their caches); distinct calls move theta_2 by a thousandth of a degree each time, "
        "so that no cache answers. Times faster: before / after, round by round.",
        "",
        table(ba),
        "",
        f"fem's exponent of wall time in DOFs from {ex['fit_from']:.0e}: {fits or '-'}.",
    ]


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m benchmarks.before_after``: measure and print the table."""
    from flexmodes.blas import blas_threads

    p = argparse.ArgumentParser(prog="python -m benchmarks.before_after", description=__doc__)
    p.add_argument("--before", default=None, metavar="DIR", help="a source tree to compare")
    p.add_argument("--rounds", type=int, default=15, metavar="N", help="rounds (15)")
    args = p.parse_args(argv)
    with blas_threads(1):
        ba = measure(BeforeAfterConfig(before=args.before, rounds=args.rounds))
    print(table(ba))
    for row in summary_rows(ba):
        print(" | ".join(row))
    return 0


if __name__ == "__main__":
    sys.exit(main())
