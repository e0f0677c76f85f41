"""Export a processed session for OpenSim: markers, GRF, a sagittal leg model, IK and ID setups.

Files written to the output folder (``NAME`` = ``<subject>_<session>``; docs/interfaces.md
"C3D and OpenSim"):

==============================  ==========================================================
``NAME.trc``                    the Kinect joint centres as markers (mm), 100 Hz
``NAME_grf.mot``                per foot ``ground_force_{l,r}_v*`` (N), ``_p*`` (m, CoP),
                                ``ground_torque_{l,r}_*`` (N·m, 0)
``NAME_external_loads.xml``     one ExternalForce per foot (on ``foot_l``/``foot_r``,
                                force and point in ground)
``NAME.osim``                   the sagittal leg model (below)
``NAME_ik_setup.xml``           InverseKinematicsTool on the leg markers
``NAME_id_setup.xml``           InverseDynamicsTool on the IK result and the GRF
``NAME_ik.mot``, ``NAME_id.sto``  with ``run``: OpenSim's results
==============================  ==========================================================

Axes: OpenSim's ground is right-handed, y up: (x, y, z) = (lab x, lab y, -lab z) = (forward,
up, right). The lab frame (z to the subject's left) is left-handed, so its z changes sign; the
sagittal moments' axis, x × y of the lab's x-y plane (docs/torque_convention.md), is then
OpenSim's +z, and the pin joints turn about +z: OpenSim's ``knee_l_moment`` is jumplab's
``left_knee_Nm`` with the same sign (extensor > 0), ``ankle_l_moment`` its ``left_ankle_Nm``.

Inputs are those of the torque stage (:mod:`pipeline.torque_session`, docs/model.md §8) over
the whole session on its 100 Hz grid: the unfiltered joints (gaps bridged) and insoles, the
forces on the weight scale of the session's quiet standing (the torque stage takes each
jump's own standing before it, :func:`pipeline.torque_session.force_scale`; the two agree to
the insoles' unloaded reading, under 1 %), everything low-passed once at the stage's ``cutoff_hz``; the horizontal GRF estimated as the
stage does (``horizontal_force``); both as the session's stage ran (:func:`torque_parameters`).
IK and ID therefore get the same, already filtered, inputs (the ID setup filters nothing
more: ``lowpass_cutoff_frequency_for_coordinates`` = -1).

Model (sagittal): per leg a thigh on ground by a PlanarJoint ``hip_{l,r}`` (``_rz``, ``_tx``,
``_ty``: the hip's flexion and position; no pelvis, no upper body: the knee and ankle moments
depend only on the segments below them and the GRF), a PinJoint ``knee_{l,r}`` and a PinJoint
``ankle_{l,r}``, all about z. Segment masses, CoM fractions and transverse inertias are the
Hanavan model's (:meth:`pipeline.body.BodyModel.summary`); lengths are the median sagittal
distances between the exported joints, the lever arms the 2-D inverse dynamics sees. Markers
``HIP_*``, ``KNEE_*``, ``ANKLE_*``, ``FOOT_*`` sit at the joint centres (``FOOT`` on the
foot's long axis).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pipeline.errors import JumplabError
from pipeline.io.atomic import write_text
from pipeline.io.channels import JOINT_NAMES

SIDES = ("left", "right")
SHORT = {"left": "l", "right": "r"}
SEGMENTS = ("thigh", "shank", "foot")
LEG_MARKERS = ("HIP", "KNEE", "ANKLE", "FOOT")
IK_SETTLE = 1e-6
"""IK accuracy (OpenSim's convergence criterion)."""


def lab_to_opensim(p_lab: np.ndarray) -> np.ndarray:
    """Lab (x fwd, y up, z left) -> OpenSim ground (x fwd, y up, z right), same unit."""
    p = np.array(p_lab, dtype=float)
    p[..., 2] *= -1.0
    return p


@dataclass(frozen=True)
class Trial:
    """The session on the torque grid (s, Kinect clock), all inputs filtered at ``cutoff_hz``:
    joints (n, 3) m lab frame, per side GRF ``fx_N``, ``fy_N`` and CoP ``cop_x_m``, and the
    Hanavan segments (:meth:`pipeline.body.BodyModel.summary`)."""

    name: str
    time_s: np.ndarray
    joints: dict[str, np.ndarray]
    grf: dict[str, dict[str, np.ndarray]]
    segments: dict[str, dict]
    cutoff_hz: float


def torque_parameters(session_out_dir: str | Path) -> dict:
    """The parameters the session's torque stage ran with (its ``provenance.json``), else the
    stage's defaults."""
    import json

    from pipeline.engine.cache import PROVENANCE_FILE
    from pipeline.stages import BY_NAME, defaults

    params = defaults("torque")
    path = Path(session_out_dir) / BY_NAME["torque"].folder / PROVENANCE_FILE
    if path.is_file():
        try:
            params |= json.loads(path.read_text(encoding="utf-8")).get("params", {})
        except (OSError, ValueError) as err:
            raise JumplabError(f"cannot read the stage's provenance ({err})", path=path) from None
    return params


def session_trial(
    results: dict, *, params: dict | None = None, cutoff_hz: float | None = None
) -> Trial:
    """The :class:`Trial` of a session's stored stage results (:func:`pipeline.export_mcap.
    session_results`): the torque stage's inputs over the whole record (module docstring).
    ``params``: the torque stage's (:func:`torque_parameters`; None = its defaults) for the
    cut-off and the horizontal force; ``cutoff_hz`` overrides the cut-off (Hz)."""
    from pipeline.filters import lowpass
    from pipeline.io.moticon import insole_outline_m
    from pipeline.landings import bridge_insole_gaps, quiet_standing_weight_N
    from pipeline.stages import defaults
    from pipeline.torque_session import (
        GRID_RATE_HZ,
        PAD_S,
        force_scale,
        inputs_on_grid,
        landing_curve,
        session_inputs,
    )

    params = defaults("torque") if params is None else params
    cutoff_hz = float(params["cutoff_hz"] if cutoff_hz is None else cutoff_hz)
    session, body = results["ingest"].session, results["com"].body
    model, insoles, size, mass_kg = session_inputs(results)
    names = [n for n in JOINT_NAMES if n in model.channels]
    joints = model.select(names)
    bridged = bridge_insole_gaps(
        insoles.select([f"{s}_{c}" for s in SIDES for c in ("force_N", "cop")])
    )
    start = max(joints.time[0], insoles.time[0])
    stop = min(joints.time[-1], insoles.time[-1])
    if stop - start < 2 * PAD_S + 1.0:
        raise JumplabError("the Kinect and insole records overlap by less than 2 s")
    grid = start + np.arange(int((stop - start) * GRID_RATE_HZ)) / GRID_RATE_HZ
    gain, offset = force_scale(mass_kg, quiet_standing_weight_N(bridged))
    inputs = inputs_on_grid(
        joints, bridged, grid, insole_outline_m(size)[1], grid, {}, gain, offset
    )
    curve = landing_curve(
        inputs,
        body,
        mass_kg=mass_kg,
        cutoff_hz=cutoff_hz,
        horizontal_force=params["horizontal_force"],
    )
    keep = slice(int(round(PAD_S * GRID_RATE_HZ)), len(grid) - int(round(PAD_S * GRID_RATE_HZ)))
    filtered = {n: lowpass(inputs.joints[n], GRID_RATE_HZ, cutoff_hz)[keep] for n in names}
    grf = {
        s: {k: np.asarray(curve[f"{s}_{k}"], float) for k in ("fx_N", "fy_N", "cop_x_m")}
        for s in SIDES
    }
    name = f"{session.subject.id}_{session.manifest.get('id', 'session')}"
    return Trial(name, curve.time, filtered, grf, body.summary(), cutoff_hz)


def leg_geometry(trial: Trial, side: str) -> dict[str, float]:
    """Sagittal lengths (m) of the thigh, shank and foot (median hip-knee, knee-ankle and
    ankle-FOOT distances in the x-y plane) and the leg's plane (OpenSim z, m)."""
    S = side.upper()
    j = {m: trial.joints[f"{m}_{S}"] for m in LEG_MARKERS}
    out = {}
    for seg, (a, b) in zip(SEGMENTS, itertools.pairwise(LEG_MARKERS), strict=True):
        out[f"{seg}_m"] = float(np.nanmedian(np.hypot(*(j[b] - j[a])[:, :2].T)))
    out["z_m"] = float(np.nanmedian(lab_to_opensim(j["HIP"])[:, 2]))
    return out


def _v(*values: float) -> str:
    return " ".join(f"{v:.10g}" for v in values)


def _coordinate(name: str, lo: float, hi: float) -> str:
    return (
        f'<Coordinate name="{name}"><range>{_v(lo, hi)}</range><clamped>false</clamped>'
        "<locked>false</locked></Coordinate>"
    )


def _frame(name: str, parent: str, at: tuple[float, float, float]) -> str:
    return (
        f'<PhysicalOffsetFrame name="{name}"><socket_parent>{parent}</socket_parent>'
        f"<translation>{_v(*at)}</translation><orientation>0 0 0</orientation>"
        "</PhysicalOffsetFrame>"
    )


def _joint(kind: str, name: str, parent: str, at_parent, child: str, coords: list[str]) -> str:
    return (
        f'<{kind} name="{name}"><socket_parent_frame>{name}_parent</socket_parent_frame>'
        f"<socket_child_frame>{name}_child</socket_child_frame>"
        f"<coordinates>{''.join(coords)}</coordinates><frames>"
        f"{_frame(f'{name}_parent', parent, at_parent)}"
        f"{_frame(f'{name}_child', f'/bodyset/{child}', (0.0, 0.0, 0.0))}"
        f"</frames></{kind}>"
    )


def model_xml(trial: Trial) -> str:
    """The sagittal two-leg OpenSim model of ``trial`` (module docstring), as .osim XML."""
    bodies, joints, markers = [], [], []
    for side in SIDES:
        s, S = SHORT[side], side.upper()
        geo = leg_geometry(trial, side)
        for seg in SEGMENTS:
            p = trial.segments[f"{seg}_{side}"]
            length, f = geo[f"{seg}_m"], float(p["com_fraction"])
            long, trans = (float(v) for v in p["inertia_kgm2"][:2])
            # thigh and shank hang along -y from their proximal joint; the foot points along +x
            com = (f * length, 0.0, 0.0) if seg == "foot" else (0.0, -f * length, 0.0)
            inertia = (long, trans, trans) if seg == "foot" else (trans, long, trans)
            bodies.append(
                f'<Body name="{seg}_{s}"><mass>{_v(p["mass_kg"])}</mass>'
                f"<mass_center>{_v(*com)}</mass_center>"
                f"<inertia>{_v(*inertia, 0, 0, 0)}</inertia></Body>"
            )
        hip = [_coordinate(f"hip_{s}_rz", -np.pi, np.pi)]
        hip += [_coordinate(f"hip_{s}_t{a}", -20.0, 20.0) for a in "xy"]
        joints.append(
            _joint("PlanarJoint", f"hip_{s}", "/ground", (0, 0, geo["z_m"]), f"thigh_{s}", hip)
        )
        for name, parent, child, seg in (
            ("knee", "thigh", "shank", "thigh"),
            ("ankle", "shank", "foot", "shank"),
        ):
            coord = [_coordinate(f"{name}_{s}", -np.pi, np.pi)]
            at = (0.0, -geo[f"{seg}_m"], 0.0)
            joints.append(
                _joint(
                    "PinJoint", f"{name}_{s}", f"/bodyset/{parent}_{s}", at, f"{child}_{s}", coord
                )
            )
        for marker, body, at in (
            ("HIP", "thigh", (0.0, 0.0, 0.0)),
            ("KNEE", "shank", (0.0, 0.0, 0.0)),
            ("ANKLE", "foot", (0.0, 0.0, 0.0)),
            ("FOOT", "foot", (geo["foot_m"], 0.0, 0.0)),
        ):
            markers.append(
                f'<Marker name="{marker}_{S}"><socket_parent_frame>/bodyset/{body}_{s}'
                f"</socket_parent_frame><location>{_v(*at)}</location></Marker>"
            )
    return (
        '<?xml version="1.0" encoding="UTF-8" ?>\n<OpenSimDocument Version="40000">\n'
        f'<Model name="{trial.name}"><credits>jumplab: sagittal legs from the Hanavan segments'
        "</credits><gravity>0 -9.81 0</gravity>"
        f"<BodySet><objects>{''.join(bodies)}</objects></BodySet>"
        f"<JointSet><objects>{''.join(joints)}</objects></JointSet>"
        f"<MarkerSet><objects>{''.join(markers)}</objects></MarkerSet>"
        "</Model>\n</OpenSimDocument>\n"
    )


def trc_text(trial: Trial) -> str:
    """The joint centres as an OpenSim TRC (mm, OpenSim axes), one marker per Kinect joint."""
    names = list(trial.joints)
    n = len(trial.time_s)
    rate = 1.0 / float(np.median(np.diff(trial.time_s)))
    head = [
        f"PathFileType\t4\t(X/Y/Z)\t{trial.name}.trc",
        "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame"
        "\tOrigNumFrames",
        f"{rate:g}\t{rate:g}\t{n}\t{len(names)}\tmm\t{rate:g}\t1\t{n}",
        "Frame#\tTime\t" + "\t\t\t".join(names) + "\t\t",
        "\t\t" + "\t".join(f"X{k}\tY{k}\tZ{k}" for k in range(1, len(names) + 1)),
        "",
    ]
    xyz = np.concatenate([1000.0 * lab_to_opensim(trial.joints[m]) for m in names], axis=1)
    rows = []
    for i in range(n):
        values = "\t".join("" if not np.isfinite(v) else f"{v:.6f}" for v in xyz[i])
        rows.append(f"{i + 1}\t{trial.time_s[i]:.6f}\t{values}")
    return "\n".join(head + rows) + "\n"


def grf_columns(trial: Trial) -> dict[str, np.ndarray]:
    """The GRF .mot's columns (OpenSim axes): per foot force (N), CoP (m) in the leg's plane on
    the floor (y = 0), torque (N·m, 0); a missing force is 0, its CoP under the ankle."""
    out = {"time": trial.time_s}
    zero = np.zeros(len(trial.time_s))
    for side in SIDES:
        s = SHORT[side]
        g, z = trial.grf[side], leg_geometry(trial, side)["z_m"]
        ankle_x = trial.joints[f"ANKLE_{side.upper()}"][:, 0]
        cop = np.where(np.isfinite(g["cop_x_m"]), g["cop_x_m"], ankle_x)
        out |= {
            f"ground_force_{s}_vx": np.nan_to_num(g["fx_N"]),
            f"ground_force_{s}_vy": np.nan_to_num(g["fy_N"]),
            f"ground_force_{s}_vz": zero,
            f"ground_force_{s}_px": np.nan_to_num(cop),
            f"ground_force_{s}_py": zero,
            f"ground_force_{s}_pz": zero + z,
            **{f"ground_torque_{s}_{a}": zero for a in "xyz"},
        }
    return out


def mot_text(name: str, columns: dict[str, np.ndarray]) -> str:
    """An OpenSim .mot storage file of ``columns`` (the first is the time)."""
    n = len(next(iter(columns.values())))
    head = [name, "version=1", f"nRows={n}", f"nColumns={len(columns)}", "inDegrees=no"]
    lines = head + ["endheader", "\t".join(columns)]
    data = np.column_stack(list(columns.values()))
    lines += ["\t".join(f"{v:.8g}" for v in row) for row in data]
    return "\n".join(lines) + "\n"


def external_loads_xml(name: str) -> str:
    forces = "".join(
        f'<ExternalForce name="grf_{s}"><applied_to_body>foot_{s}</applied_to_body>'
        "<force_expressed_in_body>ground</force_expressed_in_body>"
        "<point_expressed_in_body>ground</point_expressed_in_body>"
        f"<force_identifier>ground_force_{s}_v</force_identifier>"
        f"<point_identifier>ground_force_{s}_p</point_identifier>"
        f"<torque_identifier>ground_torque_{s}_</torque_identifier>"
        f"<data_source_name>{name}_grf.mot</data_source_name></ExternalForce>"
        for s in SHORT.values()
    )
    return (
        '<?xml version="1.0" encoding="UTF-8" ?>\n<OpenSimDocument Version="40000">\n'
        f'<ExternalLoads name="{name}_external_loads"><objects>{forces}</objects>'
        f"<datafile>{name}_grf.mot</datafile></ExternalLoads>\n</OpenSimDocument>\n"
    )


def ik_setup_xml(name: str, t0: float, t1: float) -> str:
    tasks = "".join(
        f'<IKMarkerTask name="{m}_{side.upper()}"><apply>true</apply><weight>1</weight>'
        "</IKMarkerTask>"
        for side in SIDES
        for m in LEG_MARKERS
    )
    return (
        '<?xml version="1.0" encoding="UTF-8" ?>\n<OpenSimDocument Version="40000">\n'
        f'<InverseKinematicsTool name="{name}_ik"><results_directory>.</results_directory>'
        f"<model_file>{name}.osim</model_file><constraint_weight>Inf</constraint_weight>"
        f"<accuracy>{IK_SETTLE:g}</accuracy><IKTaskSet><objects>{tasks}</objects></IKTaskSet>"
        f"<marker_file>{name}.trc</marker_file><time_range>{_v(t0, t1)}</time_range>"
        f"<output_motion_file>{name}_ik.mot</output_motion_file>"
        "<report_errors>true</report_errors><report_marker_locations>true"
        "</report_marker_locations></InverseKinematicsTool>\n</OpenSimDocument>\n"
    )


def id_setup_xml(name: str, t0: float, t1: float) -> str:
    return (
        '<?xml version="1.0" encoding="UTF-8" ?>\n<OpenSimDocument Version="40000">\n'
        f'<InverseDynamicsTool name="{name}_id"><results_directory>.</results_directory>'
        f"<model_file>{name}.osim</model_file><time_range>{_v(t0, t1)}</time_range>"
        "<forces_to_exclude>Muscles</forces_to_exclude>"
        f"<external_loads_file>{name}_external_loads.xml</external_loads_file>"
        f"<coordinates_file>{name}_ik.mot</coordinates_file>"
        "<lowpass_cutoff_frequency_for_coordinates>-1</lowpass_cutoff_frequency_for_coordinates>"
        f"<output_gen_force_file>{name}_id.sto</output_gen_force_file>"
        "</InverseDynamicsTool>\n</OpenSimDocument>\n"
    )


_EXPORTED = {
    "trc": "{}.trc",
    "grf": "{}_grf.mot",
    "external_loads": "{}_external_loads.xml",
    "model": "{}.osim",
    "ik_setup": "{}_ik_setup.xml",
    "id_setup": "{}_id_setup.xml",
}


def exported_files(out_dir: str | Path, name: str) -> dict[str, Path]:
    """The paths :func:`export_opensim` writes for trial ``name`` in ``out_dir``, by key (the
    argument :func:`run_opensim` takes)."""
    return {key: Path(out_dir) / pattern.format(name) for key, pattern in _EXPORTED.items()}


def export_opensim(trial: Trial, out_dir: str | Path) -> dict[str, Path]:
    """Write the files of the module docstring (each atomically) into ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t0, t1 = float(trial.time_s[0]), float(trial.time_s[-1])
    n = trial.name
    texts = {
        "trc": trc_text(trial),
        "grf": mot_text(f"{n}_grf", grf_columns(trial)),
        "external_loads": external_loads_xml(n),
        "model": model_xml(trial),
        "ik_setup": ik_setup_xml(n, t0, t1),
        "id_setup": id_setup_xml(n, t0, t1),
    }
    return {key: write_text(path, texts[key]) for key, path in exported_files(out, n).items()}


def run_opensim(files: dict[str, Path]) -> dict[str, Path]:
    """Run OpenSim's inverse kinematics, then inverse dynamics, on the exported setups (needs
    the ``opensim`` package, extra ``[opensim]``); the result files by name.

    OpenSim writes its results where it runs, so it runs in a temporary folder beside them on a
    copy of the exported files; what it wrote replaces the previous results only when both
    tools succeeded (a failed run leaves the folder as it was)."""
    import os
    import shutil
    import tempfile

    try:
        import opensim
    except ImportError:
        raise JumplabError(
            "--run needs the opensim package: pip install 'jumplab[opensim]'"
        ) from None
    folder = files["ik_setup"].parent
    stem = files["model"].stem
    results = {"ik": f"{stem}_ik.mot", "id": f"{stem}_id.sto"}
    here = Path.cwd()
    opensim.Logger.removeFileSink()  # no opensim.log beside the results
    opensim.Logger.setLevelString("error")
    work = Path(tempfile.mkdtemp(prefix=".opensim-", dir=folder))
    try:
        for path in files.values():
            shutil.copy2(path, work / path.name)
        os.chdir(work)  # the setups name their files relative to their folder
        try:
            for tool, setup, what in (
                (opensim.InverseKinematicsTool, files["ik_setup"], "inverse kinematics"),
                (opensim.InverseDynamicsTool, files["id_setup"], "inverse dynamics"),
            ):
                _run_tool(tool, setup, what)
        finally:
            os.chdir(here)
        copied = {path.name for path in files.values()}
        for made in sorted(work.iterdir()):  # the results, and what else OpenSim wrote
            if made.name not in copied:
                os.replace(made, folder / made.name)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return {key: folder / name for key, name in results.items()}


def _run_tool(tool, setup: Path, what: str) -> None:
    """Run one OpenSim tool from its setup file (in the working folder); its failure, or an
    error OpenSim raises, as a :class:`JumplabError` naming the setup."""
    try:
        ok = tool(setup.name).run()
    except Exception as err:  # OpenSim's errors come as RuntimeError with its message
        first = str(err).strip().splitlines()[0][:200] if str(err).strip() else type(err).__name__
        raise JumplabError(f"OpenSim's {what} failed ({first})", path=setup) from None
    if not ok:
        raise JumplabError(f"OpenSim's {what} failed", path=setup)


def read_storage(path: str | Path) -> dict[str, np.ndarray]:
    """Columns of an OpenSim .mot/.sto file (after ``endheader``) by name."""
    lines = Path(path).read_text().splitlines()
    start = next(i for i, line in enumerate(lines) if line.strip() == "endheader") + 1
    header = lines[start].split("\t")
    data = np.array([[float(v) for v in line.split("\t")] for line in lines[start + 1 :] if line])
    return {h.strip(): data[:, k] for k, h in enumerate(header)}
