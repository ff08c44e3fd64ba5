"""A new hand made from a registered one by removing fingers: its two URDFs and its YAML.

    crossdex derive-hand --from allegro --drop ring --name allegro3 --label-slot 6

Each dropped finger loses every link and joint below the last link it shares with the kept fingers and the palm;
the actuated and coupled joints, fingertip links and ``fingers`` of the YAML lose theirs; everything else (mount,
palm, retargeting frame and scale) is the source hand's. The URDFs go to ``<robots>/urdf/rm65_<name>_right.urdf``
and ``<robots>/hands/<name>_right.urdf`` (``--robots``, default the asset pack's ``robots/``) with mesh paths
rewritten relative to them, the YAML to the registry folder (``--out``, default cfg/hands or ``CROSSDEX_HANDS``).
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path

import yaml

from crossdex.errors import ConfigError
from crossdex.hands import registry
from crossdex.hands.registry import HandCfg, load_hand
from crossdex.paths import asset_root
from crossdex.scene.urdf import parse_urdf


def finger_links(root: ET.Element, tip: str, keep: Sequence[str]) -> set[str]:
    """The links of the URDF ``root`` that only the finger ending in link ``tip`` uses: the subtree below the last
    link on its path to the root that is also on a path to one of the links ``keep``."""
    parent = {j.find("child").get("link"): j.find("parent").get("link") for j in root.iter("joint")}

    def path_up(link: str) -> list[str]:
        out = [link]
        while out[-1] in parent:
            out.append(parent[out[-1]])
        return out

    shared = {link for k in keep for link in path_up(k)}
    branch = next((link for link in path_up(tip) if link not in shared and parent.get(link) in shared), None)
    if branch is None:
        raise ConfigError(f"fingertip {tip!r} shares its whole path with the kept fingers; nothing to remove")
    children: dict[str, list[str]] = {}
    for child, par in parent.items():
        children.setdefault(par, []).append(child)
    dropped, todo = set(), [branch]
    while todo:
        link = todo.pop()
        dropped.add(link)
        todo.extend(children.get(link, []))
    return dropped


def remove_links(path: Path, dropped: set[str], out: Path) -> list[str]:
    """Write the URDF ``path`` without the links ``dropped`` and their joints to ``out`` (mesh paths rewritten
    relative to it); returns the removed joints."""
    root = parse_urdf(path)
    gone = []
    for joint in list(root.iter("joint")):
        if joint.find("child").get("link") in dropped:
            root.remove(joint)
            gone.append(joint.get("name"))
    for link in list(root.iter("link")):
        if link.get("name") in dropped:
            root.remove(link)
    out.parent.mkdir(parents=True, exist_ok=True)
    for mesh in root.iter("mesh"):
        source = (path.parent / mesh.get("filename", "").removeprefix("package://")).resolve()
        mesh.set("filename", os.path.relpath(source, out.parent.resolve()))
    ET.ElementTree(root).write(out, encoding="unicode", xml_declaration=True)
    return gone


def _asset_path(path: Path) -> str:
    """``path`` relative to the asset root where it lies inside it (as the registry's URDF paths are), else absolute."""
    path, root = path.resolve(), asset_root()
    return str(path.relative_to(root)) if path.is_relative_to(root) else str(path)


def derive_hand(source: str, drop: Sequence[str], name: str, label_slot: int, robots: Path | None = None,
                out: Path | None = None, split: str = "test") -> Path:
    """Write hand ``name``: ``source`` without the fingers ``drop`` (human finger names); returns its YAML path."""
    base: HandCfg = load_hand(source)
    missing = [f for f in drop if f not in base.fingers]
    if missing or not drop:
        raise ConfigError(f"--drop {','.join(drop) or '(none)'}: give fingers of {source}: "
                          f"{', '.join(base.fingers[1:])}")
    if "thumb" in drop:
        raise ConfigError("--drop thumb: every hand keeps its thumb (retargeting and the observation need it)")
    if name in registry.hand_names():
        raise ConfigError(f"hand {name!r} exists already ({registry.hand_yaml(name)}); choose another --name")
    kept = [i for i, f in enumerate(base.fingers) if f not in drop]
    robots = (asset_root() / "robots") if robots is None else Path(robots)
    files = {"urdf": robots / "urdf" / f"rm65_{name}_right.urdf", "hand_urdf": robots / "hands" / f"{name}_right.urdf"}
    joints_gone: set[str] = set()
    for key, target in files.items():
        src = base.urdf_path if key == "urdf" else base.hand_urdf_path
        tree = parse_urdf(src)
        keep = [base.fingertip_links[i] for i in kept] + [base.palm_link]
        dropped = set().union(*(finger_links(tree, base.fingertip_links[base.fingers.index(f)], keep) for f in drop))
        joints_gone |= set(remove_links(src, dropped, target))
    data = {
        "name": name, "split": split, "urdf": _asset_path(files["urdf"]), "hand_urdf": _asset_path(files["hand_urdf"]),
        "mount_joint": base.mount_joint, "hand_root_link": base.hand_root_link, "palm_link": base.palm_link,
        "palm_offset": list(base.palm_offset), "fingertip_links": [base.fingertip_links[i] for i in kept],
        "fingers": [base.fingers[i] for i in kept], "label_slot": label_slot,
        "actuated_joints": [j for j in base.actuated_joints if j not in joints_gone],
        "coupled_joints": [{"joint": c.joint, "driver": c.driver, "multiplier": c.multiplier, "offset": c.offset}
                           for c in base.coupled_joints if c.joint not in joints_gone],
        "retarget": {k: (list(v) if isinstance(v, tuple) else v) for k, v in vars(base.retarget).items()
                     if v is not None},
        "grasp_set_back": base.grasp_set_back,
    }
    yaml_path = (registry.HANDS_DIR if out is None else Path(out)) / f"{name}.yaml"
    yaml_path.parent.mkdir(parents=True, exist_ok=True)
    header = f"# {source} without its {', '.join(drop)} finger(s), written by crossdex derive-hand\n"
    yaml_path.write_text(header + yaml.safe_dump(data, sort_keys=False, default_flow_style=None, width=110))
    registry._load_hand(yaml_path.resolve())  # the registry's own checks, on what was written
    return yaml_path
