"""The ``export`` and ``identify`` commands (parsers and handlers for :mod:`flexmodes.cli`).

Exit status as every command: 0 done, 2 bad input (:class:`~flexmodes.errors.CaseError`,
naming the option or key), 1 a solver failure.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import warnings
from pathlib import Path

import numpy as np

from flexmodes.cases import read_case
from flexmodes.errors import AccuracyWarning, CaseError, SolverError
from flexmodes.model import THEORIES, Manipulator
from flexmodes.results import SOLVERS

_CL = "<command line>"
EXPORT_KINDS = ("modes", "frf", "statespace")
_FORMATS = {
    "modes": (".csv", ".npz", ".mat", ".uff", ".unv", ".json"),
    "frf": (".csv", ".npz", ".mat", ".uff", ".unv"),
    "statespace": (".npz", ".mat"),
}


def _case(path: str, angles: str | None) -> Manipulator:
    """The case file's manipulator in the posture of ``--angles``; its plausibility warnings
    on standard error, as ``flexmodes solve`` shows them."""
    case = read_case(path)
    for w in case.warnings:
        print(f"flexmodes: warning: {w}", file=sys.stderr)
    return _with_angles(case.manipulator, angles)


def _with_angles(manipulator: Manipulator, text: str | None) -> Manipulator:
    if text is None:
        return manipulator
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        values = []
    want = manipulator.n_links - 1
    if len(values) != want or not all(math.isfinite(v) for v in values):
        raise CaseError(
            _CL, "--angles", repr(text), f"{want} comma-separated angles in degrees (theta_2 ...)"
        )
    return manipulator.with_angles(values)


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("case", help="a TOML case file (format: docs/CASE_FORMAT.md)")
    p.add_argument("--theory", choices=THEORIES, default="timoshenko")
    p.add_argument("--angles", default=None, metavar="DEG[,DEG...]", help="theta_2 ... theta_n")


def add_export_arguments(e: argparse.ArgumentParser) -> None:
    """The options of ``flexmodes export``."""
    _common(e)
    e.add_argument(
        "--out",
        required=True,
        metavar="PATH",
        help="the file to write; its suffix picks the format (.csv, .npz, .mat, .uff or "
        ".unv, .json)",
    )
    e.add_argument("--what", choices=EXPORT_KINDS, default="modes", help="default: modes")
    e.add_argument("--solver", choices=SOLVERS, default="analytic")
    e.add_argument("--modes", type=int, default=10, metavar="N", help="modes (default 10)")
    e.add_argument("--elements", type=int, default=None, metavar="N", help="fem / exudyn mesh")
    e.add_argument(
        "--inputs",
        default=None,
        metavar="SPEC[,SPEC...]",
        help="frf, statespace: torque:J, force:P:x|y, base",
    )
    e.add_argument(
        "--outputs",
        default=None,
        metavar="SPEC[,SPEC...]",
        help="frf, statespace: angle:J, disp:P:x|y, acc:P:x|y, strain:I[:X[:Y]]",
    )
    e.add_argument("--fmin", type=float, default=None, metavar="HZ", help="frf grid start")
    e.add_argument("--fmax", type=float, default=None, metavar="HZ", help="frf grid end")
    e.add_argument("--points", type=int, default=400, metavar="N", help="frf grid points")
    e.add_argument(
        "--loss-factor",
        type=float,
        default=0.0,
        metavar="ETA",
        help="frf (exact): structural loss factor of every link (complex modulus)",
    )
    e.add_argument(
        "--damping",
        type=float,
        default=0.0,
        metavar="ZETA",
        help="modal damping ratio (modal frf, statespace)",
    )
    e.add_argument(
        "--method",
        choices=("exact", "modal"),
        default="exact",
        help="frf: exact dynamic stiffness (analytic) or modal superposition (any solver)",
    )
    e.add_argument(
        "--static-correction",
        action="store_true",
        help="modal frf, statespace: add the quasi-static share of the modes left out",
    )
    e.add_argument(
        "--postures",
        default=None,
        metavar="DEG,..;DEG,..",
        help="statespace: a table over postures (theta_2 ... theta_n of each, ';' between)",
    )


def _channels(text: str | None, option: str, arm: Manipulator, parse) -> tuple:
    if not text:
        raise CaseError(_CL, option, "nothing", "one or more channel specs, comma-separated")
    return tuple(parse(s, arm, option=option) for s in text.split(",") if s.strip())


def _check_count(value: int, option: str) -> None:
    if value < 1:
        raise CaseError(_CL, option, repr(value), "an integer >= 1")


def export_command(args: argparse.Namespace) -> int:
    """Handler of ``flexmodes export``."""
    from flexmodes.channels import parse_input, parse_output

    arm = _case(args.case, args.angles)
    out = Path(args.out)
    suffix = out.suffix.lower()
    if suffix not in _FORMATS[args.what]:
        raise CaseError(
            _CL,
            "--out",
            repr(str(out)),
            f"a file ending in {', '.join(_FORMATS[args.what])} for --what {args.what}",
        )
    _check_count(args.modes, "--modes")
    if args.elements is not None:
        _check_count(args.elements, "--elements")
        if args.solver == "analytic":
            raise CaseError(_CL, "--elements", repr(args.elements), "only with fem or exudyn")
    for name in ("loss_factor", "damping"):
        v = getattr(args, name)
        if not (math.isfinite(v) and v >= 0):
            raise CaseError(_CL, "--" + name.replace("_", "-"), repr(v), "a number >= 0")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", AccuracyWarning)
        try:
            if args.what == "modes":
                _export_modes(args, arm, out, suffix)
            else:
                ins = _channels(args.inputs, "--inputs", arm, parse_input)
                outs = _channels(args.outputs, "--outputs", arm, parse_output)
                if args.what == "frf":
                    _export_frf(args, arm, out, suffix, ins, outs)
                else:
                    _export_statespace(args, arm, out, suffix, ins, outs)
        except (CaseError, SolverError):
            raise
        except ValueError as exc:
            raise CaseError(_CL, "options", str(exc), "what the solver accepts") from None
        except Exception as exc:  # a numerical breakdown: no traceback for users
            raise SolverError(args.solver, f"unexpected {type(exc).__name__}: {exc}") from exc
    for w in caught:
        if issubclass(w.category, AccuracyWarning):
            print(f"flexmodes: warning: {w.message}", file=sys.stderr)
    print(f"wrote {out}", file=sys.stderr)
    return 0


def _export_modes(args, arm: Manipulator, out: Path, suffix: str) -> None:
    from flexmodes import export
    from flexmodes.modal import modal_data

    md = modal_data(
        arm, solver=args.solver, theory=args.theory, modes=args.modes, elements=args.elements
    )
    if suffix == ".csv":
        export.write_modes_csv(out, md, arm)
    elif suffix == ".npz":
        export.write_npz(out, export.modes_arrays(md))
    elif suffix == ".mat":
        export.write_mat(out, export.modes_arrays(md))
    elif suffix in (".uff", ".unv"):
        export.write_modes_uff(out, md, arm)
    else:
        from flexmodes.solvers import solve

        result = solve(
            arm, solver=args.solver, theory=args.theory, modes=args.modes, elements=args.elements
        )
        doc = result.to_dict(include_shapes=True, modal=md.to_dict())
        out.write_text(json.dumps(doc, allow_nan=False), encoding="utf-8")


def _grid(args, arm: Manipulator) -> np.ndarray:
    from flexmodes import export

    f_min, f_max = args.fmin, args.fmax
    if f_max is None:
        import analytic

        f_max = 1.2 * float(
            analytic.solve(arm, theory=args.theory, modes=args.modes).frequencies_hz[-1]
        )
    if f_min is None:
        f_min = f_max / args.points
    if not (math.isfinite(f_min) and math.isfinite(f_max) and 0 < f_min < f_max):
        raise CaseError(_CL, "--fmin/--fmax", f"{f_min!r} .. {f_max!r}", "0 < fmin < fmax (Hz)")
    _check_count(args.points, "--points")
    return export.frequency_grid(f_min, f_max, args.points)


def _export_frf(args, arm, out: Path, suffix: str, ins, outs) -> None:
    from flexmodes import export
    from flexmodes.modal import exact_frequency_response, modal_model

    w = _grid(args, arm)
    if args.method == "exact":
        if args.solver != "analytic":
            raise CaseError(_CL, "--method", "exact", "--solver analytic (or --method modal)")
        frf = exact_frequency_response(
            arm, theory=args.theory, inputs=ins, outputs=outs, omega=w, loss_factor=args.loss_factor
        )
    else:
        mm = modal_model(
            arm,
            solver=args.solver,
            theory=args.theory,
            modes=args.modes,
            inputs=ins,
            outputs=outs,
            damping=args.damping,
            static_correction=args.static_correction,
            elements=args.elements,
        )
        frf = mm.frequency_response(w)
    if suffix == ".csv":
        export.write_frf_csv(out, frf)
    elif suffix == ".npz":
        export.write_npz(out, export.frf_arrays(frf))
    elif suffix == ".mat":
        export.write_mat(out, export.frf_arrays(frf))
    else:
        export.write_frf_uff(out, frf, arm)


def _export_statespace(args, arm, out: Path, suffix: str, ins, outs) -> None:
    from flexmodes import export
    from flexmodes.modal import modal_model
    from flexmodes.statespace import posture_table, state_space

    kw = dict(
        solver=args.solver,
        theory=args.theory,
        modes=args.modes,
        inputs=ins,
        outputs=outs,
        damping=args.damping,
        static_correction=args.static_correction,
        elements=args.elements,
    )
    if args.postures:
        rows = [r for r in args.postures.split(";") if r.strip()]
        try:
            grid = np.array([[float(v) for v in r.split(",")] for r in rows])
        except ValueError:
            grid = np.zeros((0, 0))
        if grid.ndim != 2 or grid.shape[0] == 0 or grid.shape[1] != arm.n_links - 1:
            raise CaseError(
                _CL,
                "--postures",
                repr(args.postures),
                f"postures of {arm.n_links - 1} angles each, e.g. 45,90;50,90",
            )
        arrays = posture_table(arm, grid, **kw).arrays()
    else:
        arrays = state_space(modal_model(arm, **kw)).arrays()
    (export.write_npz if suffix == ".npz" else export.write_mat)(out, arrays)


def add_identify_arguments(i: argparse.ArgumentParser) -> None:
    """The options of ``flexmodes identify``."""
    _common(i)
    i.add_argument(
        "--measured",
        required=True,
        metavar="FILE.csv",
        help="measured frequencies: header mode,frequency_hz[,std_hz]",
    )
    i.add_argument(
        "--free",
        required=True,
        metavar="KEY[,KEY...]",
        help="case parameters to fit, e.g. joints[1].stiffness,links[2].tip_mass (0-based)",
    )
    i.add_argument(
        "--measured-shapes",
        default=None,
        metavar="FILE.csv",
        help="measured mode shapes (header mode,link,x_m,ux,uy): pair modes by MAC",
    )
    i.add_argument(
        "--out",
        default=None,
        metavar="PATH",
        help="the updated case file (default: CASE.identified.toml in the current folder)",
    )
    i.add_argument("--json", action="store_true", help="print one JSON document")


def identify_command(args: argparse.Namespace) -> int:
    """Handler of ``flexmodes identify``."""
    from flexmodes.identify import identify, read_measured, read_shapes, updated_case_text

    arm = _case(args.case, args.angles)
    measured = read_measured(args.measured)
    free = [k for k in args.free.split(",") if k.strip()]
    shapes = read_shapes(args.measured_shapes, arm) if args.measured_shapes else None
    try:
        result = identify(arm, measured, free, theory=args.theory, shapes=shapes)
    except (CaseError, SolverError):
        raise
    except ValueError as exc:
        raise CaseError(_CL, "options", str(exc), "what the fit accepts") from None
    except Exception as exc:  # a numerical breakdown: no traceback for users
        raise SolverError(
            "analytic", f"identification failed: {type(exc).__name__}: {exc}"
        ) from exc
    out = Path(args.out) if args.out else Path(Path(args.case).stem + ".identified.toml")
    text = updated_case_text(args.case, result)
    out.write_text(text, encoding="utf-8")
    for note in result.warnings:
        print(f"flexmodes: warning: {note}", file=sys.stderr)
    if args.json:
        doc = {
            "schema": "flexmodes.identify/1",
            "case": arm.name,
            "theory": args.theory,
            **result.to_dict(),
            "updated_case": {"path": str(out), "toml": text},
        }
        print(json.dumps(doc, allow_nan=False))
        return 0
    print(f"{arm.name}: {len(free)} parameter(s) fitted to {measured.mode.size} frequencies")
    print(f"{'key':<24} {'initial':>14} {'fitted':>14} {'95 % interval':>32}")
    for f in result.fitted:
        lo, hi = f.ci95
        print(f"{f.key:<24} {f.initial:>14.6g} {f.value:>14.6g}   [{lo:.6g}, {hi:.6g}]")
    print(f"{'mode':>4} {'measured (Hz)':>16} {'model (Hz)':>16} {'residual':>12}")
    for m, fm, fx in zip(measured.mode, measured.frequency_hz, result.model_hz, strict=True):
        print(f"{m:>4} {fm:>16.8g} {fx:>16.8g} {fx - fm:>12.3g}")
    print(f"updated case: {out}")
    return 0
