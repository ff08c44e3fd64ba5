"""URDF sanity report of a hand: masses, inertias and centres of mass against each link's geometry, joint limits
and mimic couplings.

    crossdex hand-check [HAND|all ...]

Checked in both URDFs of a hand (``urdf``: arm + hand, simulated; ``hand_urdf``: retargeting):

* each ``<inertial>``: mass finite and > 0; inertia finite, positive definite, its principal moments obeying the
  triangle inequality (``I1 + I2 >= I3``, to :data:`TRIANGLE_TOL`; a zero inertia is a point mass, fine on a link
  without geometry); the centre of mass inside the link's geometry bounding box (collision and visual meshes and
  primitives, in the link frame) widened by :data:`COM_MARGIN_M` plus :data:`COM_MARGIN_FRAC` of its largest side;
  the radius of gyration at most the box's diagonal;
* each ``revolute`` / ``prismatic`` joint: a ``<limit>`` with finite ``lower < upper``;
* each ``<mimic>``: it names a joint of the URDF other than its own, with a finite multiplier and offset.

:func:`warn_hand` emits one :class:`UrdfWarning` per hand that names the hand and its findings (file, link or joint,
value), once per process, when the hand's scene is first built (``crossdex.scene.builder.build_scene_spec``); the
hand still loads. ``crossdex hand-check`` prints the whole report (:func:`format_report`).
"""

from __future__ import annotations

import functools
import math
import warnings
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from crossdex.hands.registry import HandCfg, load_hand, resolve_hands
from crossdex.paths import asset_root
from crossdex.scene.urdf import parse_urdf

COM_MARGIN_M = 0.005  # a centre of mass may sit this far outside its link's geometry box ...
COM_MARGIN_FRAC = 0.1  # ... plus this share of the box's largest side
TRIANGLE_TOL = 1e-3  # relative: I1 + I2 >= (1 - TRIANGLE_TOL) I3
WARN_SHOWN = 3  # findings spelled out in a hand's warning


class UrdfWarning(UserWarning):
    """An implausible value in a hand's URDF (the hand still loads)."""


@dataclass(frozen=True)
class Finding:
    """One implausible value: ``file`` (relative to the asset root), ``kind`` ("link" or "joint"), its ``name``,
    and what is wrong with which value."""

    file: str
    kind: str
    name: str
    message: str

    def line(self) -> str:
        return f"{self.file}: {self.kind} {self.name!r}: {self.message}"


@dataclass(frozen=True)
class UrdfReport:
    """The findings of one URDF and what was checked."""

    file: str
    links: int  # links with an <inertial>
    joints: int  # revolute and prismatic joints
    mimics: int
    findings: tuple[Finding, ...]


def _floats(text: str | None, n: int, default: float = 0.0) -> np.ndarray:
    values = [float(v) for v in (text or "").split()]
    return np.array(values if len(values) == n else [default] * n, dtype=np.float64)


def _rpy_matrix(rpy: np.ndarray) -> np.ndarray:
    (cr, cp, cy), (sr, sp, sy) = np.cos(rpy), np.sin(rpy)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


@functools.cache
def _mesh_vertices(path: Path) -> np.ndarray:
    mesh = trimesh.load(path, process=False, force="mesh")
    return np.asarray(mesh.vertices, dtype=np.float64)


def _geometry_points(geometry: ET.Element, urdf: Path) -> np.ndarray | None:
    """Points spanning one ``<geometry>`` in its own frame (mesh vertices, or a primitive's box corners)."""
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=np.float64)
    if (mesh := geometry.find("mesh")) is not None:
        file = (urdf.parent / mesh.get("filename", "").removeprefix("package://")).resolve()
        try:
            vertices = _mesh_vertices(file)
        except Exception:  # a missing or unreadable mesh is the scene loader's error, not this report's
            return None
        return vertices * _floats(mesh.get("scale"), 3, 1.0)
    if (box := geometry.find("box")) is not None:
        return corners * _floats(box.get("size"), 3) / 2
    if (cyl := geometry.find("cylinder")) is not None:
        r, h = float(cyl.get("radius", 0)), float(cyl.get("length", 0))
        return corners * [r, r, h / 2]
    if (sphere := geometry.find("sphere")) is not None:
        return corners * float(sphere.get("radius", 0))
    return None


def link_bounds(link: ET.Element, urdf: Path) -> np.ndarray | None:
    """(2, 3) bounding box of a link's collision and visual geometry in the link frame; None without geometry."""
    points = []
    for element in (*link.findall("collision"), *link.findall("visual")):
        geometry = element.find("geometry")
        local = None if geometry is None else _geometry_points(geometry, urdf)
        if local is None or len(local) == 0:
            continue
        origin = element.find("origin")
        xyz = _floats(None if origin is None else origin.get("xyz"), 3)
        rpy = _floats(None if origin is None else origin.get("rpy"), 3)
        points.append(local @ _rpy_matrix(rpy).T + xyz)
    if not points:
        return None
    allp = np.vstack(points)
    return np.stack([allp.min(0), allp.max(0)])


def _check_inertial(link: ET.Element, urdf: Path) -> list[str]:
    inertial = link.find("inertial")
    if inertial is None:
        return []
    problems = []
    mass_el = inertial.find("mass")
    mass = float(mass_el.get("value", "nan")) if mass_el is not None else math.nan
    if not (math.isfinite(mass) and mass > 0):
        problems.append(f"mass {mass:g} kg (must be finite and > 0)")
    el = inertial.find("inertia")
    keys = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
    v = {k: float(el.get(k, "0")) if el is not None else 0.0 for k in keys}
    tensor = np.array([[v["ixx"], v["ixy"], v["ixz"]], [v["ixy"], v["iyy"], v["iyz"]], [v["ixz"], v["iyz"], v["izz"]]])
    bounds = link_bounds(link, urdf)
    moments = None
    if not np.isfinite(tensor).all():
        problems.append("inertia has non-finite entries")
    elif bounds is None and not tensor.any():
        pass  # a point mass on a frame without geometry (a fingertip marker)
    else:
        moments = np.sort(np.linalg.eigvalsh(tensor))
        shown = ", ".join(f"{m:.3g}" for m in moments)
        if moments[0] <= 0:
            problems.append(f"inertia not positive definite (principal moments {shown} kg m^2)")
        elif moments[0] + moments[1] < (1 - TRIANGLE_TOL) * moments[2]:
            problems.append(f"principal moments {shown} kg m^2 break the triangle inequality (I1 + I2 < I3)")
    origin = inertial.find("origin")
    com = _floats(None if origin is None else origin.get("xyz"), 3)
    if bounds is not None:
        margin = COM_MARGIN_M + COM_MARGIN_FRAC * float((bounds[1] - bounds[0]).max())
        outside = float(np.maximum(np.maximum(bounds[0] - com, com - bounds[1]), 0).max())
        if outside > margin:
            box = " to ".join("(" + ", ".join(f"{x:.3f}" for x in b) + ")" for b in bounds)
            problems.append(f"centre of mass ({', '.join(f'{x:.3f}' for x in com)}) m lies {outside * 1000:.0f} mm "
                            f"outside its geometry's box {box} m (allowed {margin * 1000:.0f} mm)")
        if moments is not None and moments[0] > 0 and math.isfinite(mass) and mass > 0:
            gyration, diagonal = math.sqrt(moments[2] / mass), float(np.linalg.norm(bounds[1] - bounds[0]))
            if gyration > diagonal:
                problems.append(f"radius of gyration {gyration * 1000:.0f} mm (inertia {moments[2]:.3g} kg m^2, "
                                f"mass {mass:g} kg) exceeds its geometry's diagonal {diagonal * 1000:.0f} mm")
    return problems


def _check_joint(joint: ET.Element, joints: set[str]) -> list[str]:
    problems = []
    if joint.get("type") in ("revolute", "prismatic"):
        limit = joint.find("limit")
        if limit is None:
            problems.append(f"{joint.get('type')} joint without <limit>")
        else:
            lo, hi = float(limit.get("lower", "nan")), float(limit.get("upper", "nan"))
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                problems.append(f"limits lower {lo:g}, upper {hi:g} (must be finite with lower < upper)")
    if (mimic := joint.find("mimic")) is not None:
        driver = mimic.get("joint")
        if driver not in joints or driver == joint.get("name"):
            problems.append(f"mimics {driver!r}, which is not another joint of this URDF")
        for key, default in (("multiplier", "1"), ("offset", "0")):
            if not math.isfinite(value := float(mimic.get(key, default))):
                problems.append(f"mimic {key} {value:g} (must be finite)")
    return problems


def check_urdf(path: Path) -> UrdfReport:
    """The sanity report of one URDF file."""
    root = parse_urdf(path)
    try:
        file = path.resolve().relative_to(asset_root()).as_posix()
    except ValueError:
        file = str(path)
    findings: list[Finding] = []
    links = [link for link in root.iter("link") if link.find("inertial") is not None]
    for link in links:
        try:
            problems = _check_inertial(link, path)
        except ValueError as exc:  # a number that does not parse
            problems = [f"unreadable inertial value ({exc})"]
        findings += [Finding(file, "link", link.get("name", "?"), p) for p in problems]
    all_joints = root.findall("joint")
    names = {j.get("name") for j in all_joints}
    for joint in all_joints:
        try:
            problems = _check_joint(joint, names)
        except ValueError as exc:
            problems = [f"unreadable limit or mimic value ({exc})"]
        findings += [Finding(file, "joint", joint.get("name", "?"), p) for p in problems]
    moving = sum(j.get("type") in ("revolute", "prismatic") for j in all_joints)
    mimics = sum(j.find("mimic") is not None for j in all_joints)
    return UrdfReport(file, len(links), moving, mimics, tuple(findings))


def hand_report(hand: str) -> list[UrdfReport]:
    """The reports of registered ``hand``'s URDFs (arm + hand, then hand only)."""
    cfg = load_hand(hand)
    return [check_urdf(asset_root() / rel) for rel in dict.fromkeys((cfg.urdf, cfg.hand_urdf))]


def urdf_findings(*files: str) -> tuple[Finding, ...]:
    """The findings of URDF ``files`` (relative to the asset root), one per link or joint and problem: a link in
    several files (the hand in both of a hand's URDFs) counts once."""
    unique: dict[tuple[str, str, str], Finding] = {}
    for rel in dict.fromkeys(files):
        for f in check_urdf(asset_root() / rel).findings:
            unique.setdefault((f.kind, f.name, f.message), f)
    return tuple(unique.values())


def warn_hand(hand: HandCfg) -> tuple[Finding, ...]:
    """:func:`warn_urdfs` of ``hand``'s two URDFs."""
    return warn_urdfs(hand.name, hand.urdf, hand.hand_urdf)


@functools.cache
def warn_urdfs(hand: str, *files: str) -> tuple[Finding, ...]:
    """One :class:`UrdfWarning` naming the implausible values of ``hand``'s URDF ``files`` (the first
    :data:`WARN_SHOWN`, and how many more), once per hand and files in a process; returns the findings."""
    findings = urdf_findings(*files)
    if findings:
        shown = "; ".join(f.line() for f in findings[:WARN_SHOWN])
        more = f"; and {len(findings) - WARN_SHOWN} more" if len(findings) > WARN_SHOWN else ""
        warnings.warn(f"hand {hand}: {len(findings)} implausible URDF value{'s' * (len(findings) > 1)} "
                      f"(`crossdex hand-check {hand}` lists them): {shown}{more}", UrdfWarning,
                      stacklevel=4)
    return findings


def format_report(hand: str, reports: list[UrdfReport]) -> str:
    lines = []
    for r in reports:
        lines.append(f"{hand}: {r.file}: {r.links} links with inertia, {r.joints} moving joints, {r.mimics} mimic "
                     f"couplings: {len(r.findings) or 'no'} finding{'' if len(r.findings) == 1 else 's'}")
        lines += [f"  {f.kind} {f.name!r}: {f.message}" for f in r.findings]
    return "\n".join(lines)


def hands_report(specs: list[str]) -> str:
    """The whole report of the hands ``specs`` name (names, train, test or all; each hand once)."""
    hands = list(dict.fromkeys(h for spec in specs for h in resolve_hands(spec)))
    reports = {hand: hand_report(hand) for hand in hands}
    return "\n".join(format_report(hand, r) for hand, r in reports.items())
