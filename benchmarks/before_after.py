"""fem's and exudyn's fixed costs and fem's cost exponent, against an older tree, interleaved.

The targets: ``fem.solve`` of the three-link arm (cases/three_link_industrial.toml at
theta = (45, 90) deg, Timoshenko, 10 modes) at 22 elements a link in at most 5 ms;
``fem.exudyn_model.solve`` at 29 elements a link twice as fast as the older tree, both
theories, on repeated calls and on a new posture each call; fem's cost exponent at most 1.1
above 1e4 DOFs. Times are medians after warm-up calls, on one BLAS thread.

Three kinds of call are timed. *Repeated*: the same request again and again, one call of
each tree in turn; fem and exudyn then answer their error estimate's comparison mesh from
a cache (a pure function of the request: :func:`fem.modal._coarse_eigenvalues`,
``fem.exudyn_model._second_eigenvalues``). *Back to back* (fem): the same, but a chunk of
consecutive calls in one child before the other tree's chunk, so that the processor's caches
hold the solver's code and data as in a loop of calls (the "median warm" the 5 ms target
names; a call right after the other tree's call starts with its caches refilled by that tree);
the median of the chunks' medians. *Distinct*: every call a posture of its own
(theta_2 = 45 deg plus a thousandth of a degree a call), so that no cache keyed on the request
answers: the cost of a new posture, as in a posture map (what does not depend on the posture,
fem's matrices in relative coordinates and their factorisations, ``fem.assembly._posture_free``,
is shared by the postures of one arm, as in a posture map).

Wall and CPU time. The children report both for each solve (``time.perf_counter`` and
``time.process_time``). On a machine shared with other work the wall time includes the time
the process waited for a core, so the targets are judged on the CPU medians (one BLAS thread:
the CPU time of the solve itself); the wall medians are reported beside them, with the load.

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

from benchmarks.timing import Timing, fit_exponent, ms, ratio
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
    chunks, chunk_calls : int
        Back-to-back fem timing: rounds of one chunk of each tree (after one untimed round),
        ``chunk_calls`` consecutive calls a chunk.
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
    chunks: int = 6
    chunk_calls: int = 20
    fem_elements: int = 22
    exudyn_elements: int = 29
    exudyn_theories: tuple[str, ...] = ("timoshenko", "euler-bernoulli")
    exponent_dofs: tuple[float, ...] = (1e4, 3e4, 1e5, 3e5, 1e6)
    exponent_rounds: int = 3
    exponent_fit_from: float = 1e4


#: The child: serves one JSON request a line ({"solver", "theory", "modes", "elements",
#: "angles", optionally "repeat"}) with one line {"s": wall seconds of the solve, "cpu": its
#: CPU seconds (the process's, one BLAS thread), "f": frequencies in Hz}; with "repeat" k,
#: the medians of k consecutive solves.
_CHILD = r"""
import json, statistics, sys, time, warnings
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
    walls, cpus = [], []
    for _ in range(req.get("repeat", 1)):
        t0, c0 = time.perf_counter(), time.process_time()
        res = solve(case, theory=req["theory"], modes=req["modes"], elements=req["elements"])
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    s, cpu = statistics.median(walls), statistics.median(cpus)
    print(json.dumps({"s": s, "cpu": cpu, "f": res.frequencies_hz.tolist()}), flush=True)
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
        """One timed solve: ``{"s": wall seconds, "cpu": CPU seconds, "f": frequencies}``."""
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
    solver: str,
    theory: str,
    elements: int,
    *,
    call: int | None,
    modes: int = 10,
    repeat: int = 1,
) -> dict[str, Any]:
    """A solve of the three-link arm (``repeat`` consecutive ones); ``call`` None is the
    file's test posture (45, 90) deg, an integer the distinct posture of that call."""
    step = 0.0 if call is None else POSTURE_STEP_DEG * (call + 1)
    return {
        "solver": solver,
        "theory": theory,
        "modes": modes,
        "elements": elements,
        "angles": [45.0 + step, 90.0],
        "repeat": repeat,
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
    cpu: dict[str, list[float]] = {name: [] for name in children}
    frequencies: dict[str, list[float]] = {}
    for k in range(warmup + rounds):
        for name, child in children.items():
            out = child.solve(make(k if distinct else None))
            if k >= warmup:
                samples[name].append(out["s"])
                cpu[name].append(out.get("cpu", out["s"]))
            frequencies[name] = out["f"]
    timings = {name: Timing.of(s) for name, s in samples.items()}
    cpu_timings = {name: Timing.of(s) for name, s in cpu.items()}
    result: dict[str, Any] = {name: t.to_dict() for name, t in timings.items()}
    result.update({f"{name}_cpu": t.to_dict() for name, t in cpu_timings.items()})
    if "before" in timings:
        result["speed_up"] = ratio(timings["before"], timings["after"]).to_dict()
        result["speed_up_cpu"] = ratio(cpu_timings["before"], cpu_timings["after"]).to_dict()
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
    load_before = os.getloadavg()[0]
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
        out["fem"]["back_to_back"] = _interleaved(
            children,
            lambda call: _request(
                "fem", "timoshenko", config.fem_elements, call=None, repeat=config.chunk_calls
            ),
            rounds=config.chunks,
            warmup=1,
            distinct=False,
        )
        out["fem"]["chunk_calls"] = config.chunk_calls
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
        out["load"] = [load_before, os.getloadavg()[0]]
        fitted = [r for r in rows if r["dofs_target"] >= config.exponent_fit_from]
        x = [r["dofs_target"] for r in fitted]
        for name in trees:
            # the CPU medians (the target's), and the wall medians beside them
            cpu = [_cpu(r, name)["median_s"] for r in fitted]
            wall = [r[name]["median_s"] for r in fitted]
            out["exponent"][name] = fit_exponent(x, cpu) if len(x) >= 2 else None
            out["exponent"][f"{name}_wall"] = fit_exponent(x, wall) if len(x) >= 2 else None
    finally:
        for child in children.values():
            child.close()
    return out


def _cpu(r: dict[str, Any], tree: str) -> dict[str, Any]:
    """CPU timing of ``tree`` in a result row (its wall timing in results made before the
    children reported CPU time)."""
    return r.get(f"{tree}_cpu", r[tree])


def _up(r: dict[str, Any]) -> float:
    """Median round-by-round speed-up of CPU time (wall where none was recorded)."""
    return float(r.get("speed_up_cpu", r["speed_up"])["median"])


def summary_rows(ba: dict[str, Any]) -> list[tuple[str, str, str, str]]:
    """(quantity, measured, target, met?) rows for the suite's headline table; targets are
    judged on CPU medians (module docstring), the wall medians shown beside them."""
    rows = []
    compared = ba.get("before_commit")
    f = ba["fem"]
    # the target's "median warm": back to back where measured (older results: repeated)
    judged = "back_to_back" if "back_to_back" in f else "repeated"
    for kind in ("back_to_back", "repeated", "distinct"):
        if kind not in f:
            continue
        r = f[kind]
        cpu = _cpu(r, "after")["median_s"]
        measured = f"{ms(cpu)} CPU, {ms(r['after']['median_s'])} wall"
        if compared:
            measured += f" (before {ms(_cpu(r, 'before')['median_s'])} CPU, {_up(r):.2f}x faster)"
        target_ms = ba["targets"]["fem_ms"]
        rows.append(
            (
                f"fem, {f['elements']} el/link, three-link arm, 10 modes, "
                f"{kind.replace('_', ' ')} calls",
                measured,
                f"<= {target_ms:g} ms" if kind == judged else "(to report)",
                ("yes" if cpu <= target_ms * 1e-3 else "NO") if kind == judged else "-",
            )
        )
    for theory, e in ba["exudyn"].items():
        for kind in ("repeated", "distinct"):
            r = e[kind]
            after = ms(_cpu(r, "after")["median_s"])
            if compared:
                up = _up(r)
                measured = (
                    f"{up:.2f}x (CPU: {ms(_cpu(r, 'before')['median_s'])} -> {after}; "
                    f"wall {r['speed_up']['median']:.2f}x)"
                )
                met = "yes" if up >= ba["targets"]["exudyn_speed_up"] else "NO"
            else:
                measured, met = f"{after} CPU (no before tree)", "-"
            rows.append(
                (
                    f"exudyn, {e['elements']} el/link, {theory}, {kind} calls: times faster "
                    f"than {compared or 'before'}",
                    measured,
                    f">= {ba['targets']['exudyn_speed_up']:g}x",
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
        "| workload | calls | "
        + " | ".join(f"{t} CPU | {t} wall" for t in trees)
        + " | times faster (CPU, wall) | max rel. diff |",
        "| --- | --- | " + " | ".join("--- | ---" for _ in trees) + " | --- | --- |",
    ]

    def cell(t: dict[str, Any]) -> str:
        return f"{ms(t['median_s'])} [{ms(t['min_s'])} - {ms(t['max_s'])}]"

    def row(label: str, kind: str, r: dict[str, Any]) -> str:
        cells = [f"{cell(_cpu(r, t))} | {cell(r[t])}" for t in trees]
        up = f"{_up(r):.2f}, {r['speed_up']['median']:.2f}" if "speed_up" in r else "-"
        diff = f"{r['max_relative_difference']:.1e}" if "max_relative_difference" in r else "-"
        return f"| {label} | {kind} | " + " | ".join(cells) + f" | {up} | {diff} |"

    f = ba["fem"]
    for kind in ("back_to_back", "repeated", "distinct"):
        if kind in f:
            label = kind.replace("_", " ")
            lines.append(row(f"fem, {f['elements']} el/link, timoshenko", label, f[kind]))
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
        f"{name} {ex[name]:.3g} (wall {ex[name + '_wall']:.3g})"
        if ex.get(name + "_wall") is not None
        else f"{name} {ex[name]:.3g}"
        for name in ("before", "after")
        if ex.get(name) is not None
    )
    load = ba.get("load")
    loads = (
        f" Load average (1 min) before and after the section: {load[0]:.2f}, {load[1]:.2f}."
        if load
        else ""
    )
    return [
        "## fem and exudyn: fixed costs, before and after",
        "",
        f"The three-link arm at (45, 90) deg, 10 modes, one BLAS thread: {compared}; medians "
        f"of {ba['rounds']} rounds after {ba['warmup']} untimed ones. Repeated calls solve the "
        "same arm each time (the comparison meshes of the error estimates then come from "
        "their caches), one call of each tree in turn; back to back (fem): chunks of "
        f"{ba['fem'].get('chunk_calls', '-')} consecutive calls, a chunk of each tree in turn, "
        "so that the processor's caches are hot as in a loop of calls (the target's median "
        "warm; the median of the chunks' medians); distinct calls move theta_2 by a "
        "thousandth of a degree each time, so that no cache keyed on the request answers. "
        "Times faster: before / after, round by round. Medians [min - max] of CPU and wall "
        "time; the targets are judged on the CPU medians (wall time on a shared machine "
        f"includes waiting for a core).{loads}",
        "",
        table(ba),
        "",
        f"fem's exponent of CPU time in DOFs from {ex['fit_from']:.0e}: {fits or '-'}.",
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
