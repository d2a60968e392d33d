"""Files out: modes, frequency responses and state-space models (docs/MODAL_MODELS.md).

- modes: CSV (one row per mode and station) and .npz (the arrays of
  :class:`~flexmodes.modal.ModalData`); Universal File Format (pyuff): dataset 164 (SI
  units), 15 (the stations as nodes) and one dataset 55 (normal mode, displacements x, y and
  the rotation about z at every node) per mode;
- frequency responses: CSV, .npz, and UFF dataset 58 (one function per input-output pair,
  frequency response function, abscissa in Hz);
- state-space models and posture tables: .npz and MATLAB .mat (scipy.io.savemat).

UFF node numbers: station k (0 .. 20) of link i (1-based) is node 1000 i + k + 1; the joint
point O_P is node P (P = 1 .. n + 1). Directions: 1 x, 2 y, 6 rotation about z, 0 a scalar
(a strain).

Only this module and the command line write files.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Any

import numpy as np
import scipy.io

from flexmodes.channels import (
    BaseRotation,
    JointAngle,
    JointTorque,
    PointForce,
    PointMotion,
    Strain,
)
from flexmodes.modal import FrequencyResponse, ModalData
from flexmodes.model import Manipulator, stations

MODE_COLUMNS = (
    "mode",
    "frequency_hz",
    "modal_mass_kg",
    "participation",
    "link",
    "x_m",
    "point_x_m",
    "point_y_m",
    "u",
    "v",
    "psi",
    "ux",
    "uy",
    "axial_force_n",
    "shear_force_n",
    "bending_moment_nm",
)


def station_nodes(manipulator: Manipulator) -> np.ndarray:
    """UFF node numbers of the stations, shape (n * 21,): 1000 i + k + 1."""
    st = stations(manipulator)
    per = st.x.shape[1]
    return (1000 * st.link + np.tile(np.arange(per), manipulator.n_links) + 1).astype(int)


def write_modes_csv(path: str | Path, data: ModalData, manipulator: Manipulator) -> None:
    """One row per mode and station (columns :data:`MODE_COLUMNS`, SI units, mass-normalised
    shapes)."""
    st = stations(manipulator)
    glob = data.global_displacement
    n, p = data.x.shape
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(MODE_COLUMNS)
        for j in range(data.n_modes):
            for i in range(n):
                for k in range(p):
                    s = i * p + k
                    w.writerow(
                        [
                            j + 1,
                            repr(float(data.frequencies_hz[j])),
                            repr(float(data.modal_mass[j])),
                            repr(float(data.participation[j])),
                            i + 1,
                            repr(float(data.x[i, k])),
                            repr(float(st.points[s, 0])),
                            repr(float(st.points[s, 1])),
                            repr(float(data.u[j, i, k])),
                            repr(float(data.v[j, i, k])),
                            repr(float(data.psi[j, i, k])),
                            repr(float(glob[j, s, 0])),
                            repr(float(glob[j, s, 1])),
                            repr(float(data.axial_force[j, i, k])),
                            repr(float(data.shear_force[j, i, k])),
                            repr(float(data.bending_moment[j, i, k])),
                        ]
                    )


def modes_arrays(data: ModalData) -> dict[str, np.ndarray]:
    """The arrays of a ModalData for .npz and .mat files."""
    return {
        "frequencies_hz": data.frequencies_hz,
        "omega": data.omega,
        "x": data.x,
        "u": data.u,
        "v": data.v,
        "psi": data.psi,
        "global_displacement": data.global_displacement,
        "axial_force": data.axial_force,
        "shear_force": data.shear_force,
        "bending_moment": data.bending_moment,
        "joint_rotation": data.joint_rotation,
        "modal_mass": data.modal_mass,
        "modal_stiffness": data.modal_stiffness,
        "participation": data.participation,
        "effective_inertia": data.effective_inertia,
        "rigid_inertia": np.array(data.rigid_inertia),
        "solver": np.array(data.solver),
        "theory": np.array(data.theory),
    }


def write_npz(path: str | Path, arrays: dict[str, np.ndarray]) -> None:
    """numpy .npz (compressed)."""
    # as Any: numpy's stubs would match a key against the keyword allow_pickle
    named: dict[str, Any] = dict(arrays)
    np.savez_compressed(path, **named)


def write_mat(path: str | Path, arrays: dict[str, np.ndarray]) -> None:
    """MATLAB .mat (scipy.io.savemat, version 5)."""
    scipy.io.savemat(path, arrays, do_compression=True, oned_as="column")


def _uff_header(manipulator: Manipulator, title: str) -> list[dict]:
    import pyuff

    st = stations(manipulator)
    nodes = station_nodes(manipulator)
    joints = manipulator.joint_positions
    units = pyuff.prepare_164(
        units_code=1,
        units_description="SI: meter (newton)",
        temp_mode=2,
        length=1.0,
        force=1.0,
        temp=1.0,
        temp_offset=273.15,
    )
    geometry = pyuff.prepare_15(
        node_nums=np.concatenate([np.arange(1, manipulator.n_links + 2), nodes]),
        def_cs=np.zeros(joints.shape[0] + nodes.size, dtype=int),
        disp_cs=np.zeros(joints.shape[0] + nodes.size, dtype=int),
        color=np.ones(joints.shape[0] + nodes.size, dtype=int),
        x=np.concatenate([joints[:, 0], st.points[:, 0]]),
        y=np.concatenate([joints[:, 1], st.points[:, 1]]),
        z=np.zeros(joints.shape[0] + nodes.size),
    )
    del title
    return [units, geometry]


def write_modes_uff(path: str | Path, data: ModalData, manipulator: Manipulator) -> None:
    """Universal File Format: datasets 164, 15 and one 55 (normal mode) per mode."""
    import pyuff

    sets = _uff_header(manipulator, data.case)
    nodes = station_nodes(manipulator)
    glob = data.global_displacement
    psi = data.psi.reshape(data.n_modes, -1)
    for j in range(data.n_modes):
        sets.append(
            pyuff.prepare_55(
                model_type=1,
                id1=f"{data.case}"[:80],
                id2=f"flexmodes {data.solver} {data.theory}"[:80],
                id3="mass-normalised mode shape (phi^T M phi = 1)",
                id4=f"mode {j + 1}",
                id5="NONE",
                analysis_type=2,
                data_ch=2,
                spec_data_type=8,
                data_type=2,
                n_data_per_node=6,
                r1=glob[j, :, 0],
                r2=glob[j, :, 1],
                r3=np.zeros(nodes.size),
                r4=np.zeros(nodes.size),
                r5=np.zeros(nodes.size),
                r6=psi[j],
                node_nums=nodes,
                load_case=1,
                mode_n=j + 1,
                modal_m=1.0,
                freq=float(data.frequencies_hz[j]),
                modal_damp_vis=0.0,
                modal_damp_his=0.0,
            )
        )
    _write_uff(path, sets)


def _write_uff(path: str | Path, sets: list[dict]) -> None:
    import pyuff

    path = Path(path)
    if path.exists():
        path.unlink()
    pyuff.UFF(str(path)).write_sets(sets, mode="add")


def _uff_channel(ch, manipulator: Manipulator) -> tuple[int, int, int]:
    """(node, direction, specific data type) of a channel in UFF terms."""
    if isinstance(ch, JointTorque):
        return ch.joint, 6, 13
    if isinstance(ch, PointForce):
        return ch.point, 1 if ch.direction == "x" else 2, 13
    if isinstance(ch, BaseRotation):
        return 1, 6, 12
    if isinstance(ch, JointAngle):
        return ch.joint, 6, 8
    if isinstance(ch, PointMotion):
        return ch.point, 1 if ch.direction == "x" else 2, 8 if ch.kind == "displacement" else 12
    if isinstance(ch, Strain):
        per = stations(manipulator).x.shape[1]
        k = round(ch.x / manipulator.links[ch.link - 1].length * (per - 1))
        return 1000 * ch.link + k + 1, 0, 3
    raise ValueError(f"not a channel: {ch!r}")


def write_frf_uff(path: str | Path, frf: FrequencyResponse, manipulator: Manipulator) -> None:
    """Universal File Format: datasets 164, 15 and one 58 (frequency response function) per
    output-input pair, complex, abscissa in Hz."""
    import pyuff

    sets = _uff_header(manipulator, manipulator.name)
    f = frf.frequency_hz
    step = np.diff(f)
    even = f.size > 1 and np.allclose(step, step[0], rtol=1e-9, atol=0.0)
    for li, out in enumerate(frf.outputs):
        rnode, rdir, rtype = _uff_channel(out, manipulator)
        for ki, inp in enumerate(frf.inputs):
            node, direction, itype = _uff_channel(inp, manipulator)
            sets.append(
                pyuff.prepare_58(
                    binary=0,
                    id1=f"{out.label} / {inp.label}"[:80],
                    id2=f"flexmodes {frf.solver}: {frf.method}"[:80],
                    id3=manipulator.name[:80],
                    id4="NONE",
                    id5="NONE",
                    func_type=4,
                    ver_num=0,
                    load_case_id=0,
                    rsp_ent_name="arm",
                    rsp_node=rnode,
                    rsp_dir=rdir,
                    ref_ent_name="arm",
                    ref_node=node,
                    ref_dir=direction,
                    abscissa_spacing=1 if even else 0,
                    abscissa_spec_data_type=18,
                    ordinate_spec_data_type=rtype,
                    orddenom_spec_data_type=itype,
                    z_axis_spec_data_type=0,
                    data=np.asarray(frf.H[:, li, ki], dtype=complex),
                    x=f,
                )
            )
    _write_uff(path, sets)


def frf_arrays(frf: FrequencyResponse) -> dict[str, np.ndarray]:
    """The arrays of a FrequencyResponse for .npz and .mat files."""
    return {
        "frequency_hz": frf.frequency_hz,
        "H": frf.H,
        "inputs": np.array([i.label for i in frf.inputs]),
        "outputs": np.array([o.label for o in frf.outputs]),
        "solver": np.array(frf.solver),
        "method": np.array(frf.method),
    }


def write_frf_csv(path: str | Path, frf: FrequencyResponse) -> None:
    """Columns frequency_hz, then the real and imaginary part of each output/input pair."""
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        head = ["frequency_hz"]
        for o in frf.outputs:
            for i in frf.inputs:
                head += [f"re {o.label} / {i.label}", f"im {o.label} / {i.label}"]
        w.writerow(head)
        for k, f in enumerate(frf.frequency_hz):
            row = [repr(float(f))]
            for li in range(len(frf.outputs)):
                for ki in range(len(frf.inputs)):
                    h = complex(frf.H[k, li, ki])
                    row += [repr(h.real), repr(h.imag)]
            w.writerow(row)


def frequency_grid(f_min: float, f_max: float, points: int) -> np.ndarray:
    """An even grid in Hz as circular frequencies (rad/s), shape (points,)."""
    return 2.0 * math.pi * np.linspace(f_min, f_max, points)
