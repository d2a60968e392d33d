"""Profile the slowest call of the suite, and time fem before and after its performance fix.

The slowest single call among those the other sections timed is profiled with cProfile. The
exact solver (``analytic/``) is not this suite's to change: when it is the slowest, its profile
is recorded and the slowest fem call is the one profiled and compared (exudyn's model builder
is not this suite's either).

Before and after. :data:`BEFORE_FEM_COMMIT` is the last commit of ``fem/`` before the fix. Its
``fem/`` is extracted from git into a temporary folder and a child process imports it in place
of the working tree's (the rest of the tree, ``flexmodes`` included, is the current one); a
second kind of child imports the current ``fem``. Children of the two kinds alternate, round
after round (before, after, before, after, ...); each warms up on a small mesh of the same
workload, times one call, and the first of each kind also profiles one more call. The ratio
is taken round by round.

Run a child by hand with ``python -m benchmarks.profiling --workload JSON [--fem-from DIR]
[--profile]``; it prints one JSON document.
"""

from __future__ import annotations

import argparse
import cProfile
import dataclasses
import io
import json
import os
import pstats
import subprocess
import sys
import tarfile
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from benchmarks.timing import Timing, ratio
from benchmarks.workloads import ROOT, Setting, Workload
from flexmodes.blas import BLAS_THREAD_VARIABLES

#: The last commit of fem/ before the benchmark suite's performance fix of fem.
BEFORE_FEM_COMMIT = "55f5c05"

#: Functions whose own time is LAPACK, ARPACK, SuperLU or the sparse matrix-vector products
#: of the eigen iteration: the work the issue keeps (the factorisation and the eigen solve),
#: not the overhead around it. Matched against cProfile's function names; numpy.linalg's
#: functions (``_linalg.py``) count as LAPACK because their LAPACK call is a ufunc that
#: cProfile does not see, so its time is theirs.
KERNEL_MARKERS: tuple[str, ...] = (
    "_linalg.py",
    "_umath_linalg",
    "SuperLU",
    "_superlu",
    "gstrf",
    "arpack",
    "csr_matvec",
    "flapack",
    "lapack",
)

#: scipy.sparse's other compiled routines (COO to CSR, sums, transposes, sorting): the
#: assembly's format conversions, compiled but not factorisation; reported apart.
SPARSE_MARKERS: tuple[str, ...] = ("_sparsetools",)


@dataclass(frozen=True)
class ProfileConfig:
    """How the profile and the before/after comparison run.

    Attributes
    ----------
    rounds : int
        Before/after rounds (one child process of each kind a round).
    top : int
        Functions listed from each profile.
    before_commit : str or None
        The fem tree to compare against; None skips the comparison.
    warmup_elements : int
        Mesh of a child's warm-up call of a fem workload (elements a link).
    """

    rounds: int = 3
    top: int = 15
    before_commit: str | None = BEFORE_FEM_COMMIT
    warmup_elements: int = 16


def kind(name: str) -> str:
    """``"kernel"`` (:data:`KERNEL_MARKERS`), ``"sparse"`` (:data:`SPARSE_MARKERS`) or
    ``"other"``: what the own time of the function ``name`` is spent on."""
    if any(marker in name for marker in KERNEL_MARKERS):
        return "kernel"
    if any(marker in name for marker in SPARSE_MARKERS):
        return "sparse"
    return "other"


def summarise(profile: cProfile.Profile, *, top: int) -> dict[str, Any]:
    """The heaviest functions of ``profile`` by own time, and the shares of the library kernels.

    Returns
    -------
    dict
        ``total_s`` (sum of own times), ``kernel_s`` and ``sparse_s`` (own time of the
        functions of each :func:`kind`), ``rows``: ``top`` dicts ``function``, ``calls``,
        ``own_s``, ``cumulative_s``, ``kind``, heaviest first, and ``fem``: the functions of the
        fem package by cumulative time (where in fem the time is spent).
    """
    stats = pstats.Stats(profile).stats  # {(file, line, name): (cc, nc, tt, ct, callers)}
    rows = []
    for (file, line, name), (_, nc, tt, ct, _) in stats.items():
        where = name if file == "~" else f"{Path(file).name}:{line}({name})"
        if file != "~" and "/fem/" in file.replace(os.sep, "/"):
            where = f"fem/{Path(file).name}:{line}({name})"
        rows.append(
            {
                "function": where,
                "calls": int(nc),
                "own_s": float(tt),
                "cumulative_s": float(ct),
                "kind": kind(where),
            }
        )
    total = sum(r["own_s"] for r in rows)
    kernel = sum(r["own_s"] for r in rows if r["kind"] == "kernel")
    sparse = sum(r["own_s"] for r in rows if r["kind"] == "sparse")
    rows.sort(key=lambda r: r["own_s"], reverse=True)
    in_fem = sorted(
        (r for r in rows if r["function"].startswith("fem/")),
        key=lambda r: r["cumulative_s"],
        reverse=True,
    )
    return {
        "total_s": total,
        "kernel_s": kernel,
        "sparse_s": sparse,
        "rows": rows[:top],
        "fem": in_fem[:top],
    }


def profile_call(workload: Workload, *, top: int) -> dict[str, Any]:
    """cProfile one call of ``workload`` in this process (warm: the suite already ran it)."""
    profile = cProfile.Profile()
    start = time.perf_counter()
    profile.enable()
    workload.run()
    profile.disable()
    elapsed = time.perf_counter() - start
    return {"elapsed_s": elapsed, **summarise(profile, top=top)}


def _warmup_workload(workload: Workload, elements: int) -> Workload:
    s = workload.setting
    if s.solver == "analytic" or s.elements is None:
        return workload
    return dataclasses.replace(
        workload, setting=Setting(s.solver, elements=min(elements, s.elements))
    )


def child(
    workload: Workload, *, fem_from: str | None, profile: bool, top: int, warmup_elements: int
) -> dict[str, Any]:
    """What a child process does: warm up, time one call, optionally profile another.

    ``fem_from`` is a folder holding another ``fem`` package, imported instead of the working
    tree's (it must be put first on ``sys.path`` before anything imports fem).
    """
    if fem_from is not None:
        sys.path.insert(0, fem_from)
    import fem

    _warmup_workload(workload, warmup_elements).run()
    start = time.perf_counter()
    workload.run()
    elapsed = time.perf_counter() - start
    out: dict[str, Any] = {"elapsed_s": elapsed, "fem_file": fem.__file__, "profile": None}
    if profile:
        out["profile"] = profile_call(workload, top=top)
    return out


def extract_fem(commit: str, into: Path) -> Path:
    """Write ``fem/`` of ``commit`` into the folder ``into``; returns ``into``.

    Raises
    ------
    RuntimeError
        When git cannot produce the tree (no git, a shallow clone without the commit).
    """
    try:
        done = subprocess.run(
            ["git", "-C", str(ROOT), "archive", "--format=tar", commit, "fem"],
            capture_output=True,
            check=True,
        )
    except (OSError, subprocess.CalledProcessError) as exc:
        detail = getattr(exc, "stderr", b"") or b""
        raise RuntimeError(
            f"git archive {commit} fem failed: {exc} {detail.decode(errors='replace').strip()}"
        ) from None
    with tarfile.open(fileobj=io.BytesIO(done.stdout)) as tar:
        tar.extractall(into, filter="data")
    return into


def _run_child(
    workload: Workload,
    *,
    fem_from: Path | None,
    profile: bool,
    config: ProfileConfig,
    blas_threads: int = 1,
) -> dict[str, Any]:
    cmd = [
        sys.executable,
        "-m",
        "benchmarks.profiling",
        "--workload",
        json.dumps(workload.to_dict()),
        "--top",
        str(config.top),
        "--warmup-elements",
        str(config.warmup_elements),
    ]
    if fem_from is not None:
        cmd += ["--fem-from", str(fem_from)]
    if profile:
        cmd.append("--profile")
    # one BLAS thread, as the suite's own timed calls (see benchmarks.suite.BLAS_THREADS)
    env = {**os.environ, **dict.fromkeys(BLAS_THREAD_VARIABLES, str(blas_threads))}
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, check=False, env=env)
    if done.returncode != 0:
        raise RuntimeError(
            f"benchmark child failed with status {done.returncode}: {done.stderr.strip()[-2000:]}"
        )
    return json.loads(done.stdout.strip().splitlines()[-1])


def before_after(workload: Workload, config: ProfileConfig) -> dict[str, Any]:
    """Time (and profile) ``workload`` with fem before and after the fix, interleaved.

    Returns
    -------
    dict
        ``commit``, ``before`` and ``after`` (timings as dicts, with the profile of the first
        child of each kind), ``speed_up`` (before over after, round by round); or ``error``
        (why the comparison could not run).
    """
    if config.before_commit is None:
        return {"error": "no before commit given"}
    with tempfile.TemporaryDirectory(prefix="flexmodes-fem-before-") as tmp:
        try:
            old = extract_fem(config.before_commit, Path(tmp))
        except RuntimeError as exc:
            return {"commit": config.before_commit, "error": str(exc)}
        samples: dict[str, list[float]] = {"before": [], "after": []}
        profiles: dict[str, Any] = {}
        files: dict[str, str] = {}
        for r in range(config.rounds):
            for key, src in (("before", old), ("after", None)):
                out = _run_child(workload, fem_from=src, profile=(r == 0), config=config)
                samples[key].append(out["elapsed_s"])
                files[key] = out["fem_file"]
                if out["profile"] is not None:
                    profiles[key] = out["profile"]
    timings = {k: Timing.of(v) for k, v in samples.items()}
    if not files["before"].startswith(tmp):
        raise RuntimeError(f"the before child imported the wrong fem: {files['before']}")
    return {
        "commit": config.before_commit,
        "workload": workload.to_dict(),
        "label": workload.label,
        "before": {**timings["before"].to_dict(), "profile": profiles.get("before")},
        "after": {**timings["after"].to_dict(), "profile": profiles.get("after")},
        "speed_up": ratio(timings["before"], timings["after"]).to_dict(),
    }


def measure(candidates: Sequence[dict[str, Any]], config: ProfileConfig) -> dict[str, Any]:
    """Profile the slowest candidate; compare fem before and after on the slowest fem one.

    Parameters
    ----------
    candidates : sequence of dict
        ``{"workload": Workload.to_dict(), "median_s": float}`` of every call the suite timed.

    Returns
    -------
    dict
        ``slowest`` (its label, time and profile), ``target`` (the fem workload compared and
        why it was chosen) and ``before_after`` (:func:`before_after`).
    """
    if not candidates:
        raise ValueError("candidates must hold at least one timed call; got none")
    slowest = max(candidates, key=lambda c: c["median_s"])
    work = Workload.from_dict(slowest["workload"])
    out: dict[str, Any] = {
        "slowest": {
            "label": work.label,
            "solver": work.setting.solver,
            "median_s": slowest["median_s"],
            "workload": slowest["workload"],
            "profile": profile_call(work, top=config.top),
        }
    }
    fem_candidates = [c for c in candidates if c["workload"]["setting"]["solver"] == "fem"]
    if work.setting.solver == "fem":
        target, why = work, "the slowest call of the suite"
    elif fem_candidates:
        best = max(fem_candidates, key=lambda c: c["median_s"])
        target = Workload.from_dict(best["workload"])
        owner = (
            "analytic/ (the exact solver)"
            if work.setting.solver == "analytic"
            else "fem/exudyn_model.py"
        )
        why = (
            f"the slowest call is {work.setting.solver}'s, whose code ({owner}) this suite does "
            "not change; the slowest fem call instead"
        )
    else:
        return {**out, "target": None, "before_after": {"error": "no fem call was timed"}}
    out["target"] = {"label": target.label, "why": why, "workload": target.to_dict()}
    out["before_after"] = before_after(target, config)
    return out


def _main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks.profiling", description="one benchmark child call"
    )
    parser.add_argument("--workload", required=True, help="Workload.to_dict() as JSON")
    parser.add_argument("--fem-from", default=None, help="a folder holding another fem package")
    parser.add_argument("--profile", action="store_true", help="also profile one call")
    parser.add_argument("--top", type=int, default=15)
    parser.add_argument("--warmup-elements", type=int, default=16)
    args = parser.parse_args(argv)
    workload = Workload.from_dict(json.loads(args.workload))
    out = child(
        workload,
        fem_from=args.fem_from,
        profile=args.profile,
        top=args.top,
        warmup_elements=args.warmup_elements,
    )
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(_main())
