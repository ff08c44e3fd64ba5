"""URDF sanity report (crossdex.hands.check): a deliberately bad URDF, the warning once per hand, the CLI (CPU)."""

from __future__ import annotations

import warnings

import pytest
from conftest import command

from crossdex.hands import hand_names, load_hand
from crossdex.hands.check import UrdfWarning, check_urdf, hand_report, warn_urdfs

BOX = '<geometry><box size="0.04 0.04 0.04"/></geometry>'
GOOD_INERTIA = 'ixx="1e-4" iyy="1e-4" izz="1e-4" ixy="0" ixz="0" iyz="0"'


def link(name: str, mass: str = "0.1", com: str = "0 0 0", inertia: str = GOOD_INERTIA, geometry: str = BOX) -> str:
    return (f'<link name="{name}"><inertial><origin xyz="{com}"/><mass value="{mass}"/><inertia {inertia}/>'
            f'</inertial><collision>{geometry}</collision></link>')


def joint(name: str, child: str, lower: str = "-1", upper: str = "1", mimic: str = "") -> str:
    return (f'<joint name="{name}" type="revolute"><parent link="base"/><child link="{child}"/><axis xyz="0 0 1"/>'
            f'<limit lower="{lower}" upper="{upper}" effort="1" velocity="1"/>{mimic}</joint>')


BAD_URDF = "".join([
    '<robot name="bad">', link("base"),
    link("light", mass="-0.2"),
    link("off_centre", com="0.3 0 0"),
    link("flat", inertia='ixx="1e-5" iyy="1e-5" izz="5e-5" ixy="0" ixz="0" iyz="0"'),
    link("negative", inertia='ixx="-1e-4" iyy="1e-4" izz="1e-4" ixy="0" ixz="0" iyz="0"'),
    link("spread", mass="0.001", inertia='ixx="1e-2" iyy="1e-2" izz="1e-2" ixy="0" ixz="0" iyz="0"'),
    '<link name="tip"><inertial><mass value="0.001"/><inertia ixx="0" iyy="0" izz="0" ixy="0" ixz="0" iyz="0"/>'
    '</inertial></link>',  # a point mass on a frame: fine
    joint("j_light", "light"), joint("j_off", "off_centre", lower="0.5", upper="0.2"),
    joint("j_flat", "flat", upper="inf"), joint("j_negative", "negative", mimic='<mimic joint="nope"/>'),
    joint("j_spread", "spread", mimic='<mimic joint="j_light" multiplier="0.5"/>'),
    '<joint name="j_tip" type="fixed"><parent link="base"/><child link="tip"/></joint>', "</robot>"])


def test_bad_urdf_names_every_implausible_value(tmp_path):
    path = tmp_path / "bad.urdf"
    path.write_text(BAD_URDF)
    report = check_urdf(path)
    assert (report.links, report.joints, report.mimics) == (7, 5, 2)
    found = {(f.kind, f.name): f.message for f in report.findings}
    assert sorted(found) == [("joint", "j_flat"), ("joint", "j_negative"), ("joint", "j_off"), ("link", "flat"),
                             ("link", "light"), ("link", "negative"), ("link", "off_centre"), ("link", "spread")]
    assert found[("link", "light")] == "mass -0.2 kg (must be finite and > 0)"
    assert "centre of mass (0.300, 0.000, 0.000) m lies 280 mm outside" in found[("link", "off_centre")]
    assert "break the triangle inequality" in found[("link", "flat")]
    assert "not positive definite (principal moments -0.0001," in found[("link", "negative")]
    assert found[("link", "spread")].startswith("radius of gyration 3162 mm")
    assert found[("joint", "j_off")] == "limits lower 0.5, upper 0.2 (must be finite with lower < upper)"
    assert found[("joint", "j_flat")] == "limits lower -1, upper inf (must be finite with lower < upper)"
    assert found[("joint", "j_negative")] == "mimics 'nope', which is not another joint of this URDF"


def test_warning_once_per_hand(tmp_path, monkeypatch):
    (tmp_path / "robots").mkdir()
    (tmp_path / "robots" / "bad.urdf").write_text(BAD_URDF)
    monkeypatch.setenv("CROSSDEX_ASSETS", str(tmp_path))
    with pytest.warns(UrdfWarning) as caught:
        findings = warn_urdfs("badhand", "robots/bad.urdf", "robots/bad.urdf")
    assert len(caught) == 1 and len(findings) == 8  # the same file twice: each finding once
    msg = str(caught[0].message)
    assert msg.startswith("hand badhand: 8 implausible URDF values (`crossdex hand-check badhand`")
    assert "robots/bad.urdf: link 'light': mass -0.2 kg" in msg and msg.endswith("; and 5 more")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert warn_urdfs("badhand", "robots/bad.urdf", "robots/bad.urdf") == findings  # no second warning


def test_registered_hands_and_cli(capsys):
    main = command("hand-check")
    for hand in hand_names():  # every registered hand's URDFs parse and are checked
        reports = hand_report(hand)
        assert reports and all(r.links > 0 and r.joints >= load_hand(hand).num_dof for r in reports)
    assert main(["inspire"]) == 0
    out = capsys.readouterr().out
    assert "inspire: robots/hands/inspire_right.urdf:" in out and "6 mimic couplings: no findings" in out
    assert main(["svh"]) == 0  # findings are warnings
    assert "  link 'right_hand_p': principal moments" in capsys.readouterr().out
    assert main(["nohand"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("error: unknown hand 'nohand'")
