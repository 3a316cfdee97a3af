"""The H5 model: generated files up to date, the paper's size and mass, inertias, limits, CLI facts.

Every figure is recomputed from the URDF text itself (XML), independently of the builder and of the
command-line code, so a wrong builder or a stale committed file fails here.
"""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yaml

from h5gym.cli import main
from h5gym.dynamics.robot import Robot
from h5gym.robots.builder import HumanoidParams, build_robot_file, build_urdf

H5_DIR = Path(__file__).resolve().parents[1] / "h5gym" / "robots" / "h5"
H5_PARAMS = H5_DIR / "h5_params.yaml"
URDF = H5_DIR / "h5.urdf"
ROBOT_FILE = H5_DIR / "h5.yaml"


def urdf_names(urdf: str) -> set[str]:
    """Every link and joint name of a URDF text."""
    return {e.get("name", "") for e in ET.fromstring(urdf) if e.tag in ("link", "joint")}


def _vec(text: str | None) -> np.ndarray:
    return np.array([float(v) for v in (text or "0 0 0").split()])


def _sub(element: ET.Element, path: str) -> ET.Element:
    found = element.find(path)
    assert found is not None, f"<{element.tag} name={element.get('name')!r}> has no <{path}>"
    return found


def _params() -> HumanoidParams:
    return HumanoidParams.model_validate(yaml.safe_load(H5_PARAMS.read_text()))


def _links(urdf: str) -> dict[str, ET.Element]:
    return {e.get("name", ""): e for e in ET.fromstring(urdf).iter("link")}


def _joints(urdf: str) -> list[ET.Element]:
    return list(ET.fromstring(urdf).iter("joint"))


def _link_origins_at_zero(urdf: str) -> dict[str, np.ndarray]:
    """World position of every link frame with every joint at zero (root at the origin), m."""
    parent = {}
    for j in _joints(urdf):
        origin = j.find("origin")
        assert origin is not None
        assert np.allclose(_vec(origin.get("rpy")), 0.0), f"joint {j.get('name')} has a rotated frame"
        child, par = j.find("child"), j.find("parent")
        assert child is not None and par is not None
        parent[child.get("link")] = (par.get("link"), _vec(origin.get("xyz")))
    pos: dict[str, np.ndarray] = {}

    def where(link: str) -> np.ndarray:
        if link not in pos:
            pos[link] = np.zeros(3) if link not in parent else where(parent[link][0]) + parent[link][1]
        return pos[link]

    for link in _links(urdf):
        where(link)
    return pos


def _half_height(geometry: ET.Element) -> float:
    box, cyl = geometry.find("box"), geometry.find("cylinder")
    if box is not None:
        return float(_vec(box.get("size"))[2]) / 2.0
    assert cyl is not None
    return float(cyl.get("length", "nan")) / 2.0


def test_committed_files_are_what_the_builder_writes() -> None:
    params = _params()
    assert URDF.read_bytes() == build_urdf(params).encode()
    assert yaml.safe_load(ROBOT_FILE.read_text()) == build_robot_file(params, URDF.name)


def test_height_is_1_30_m_sole_to_head_top(h5: Robot) -> None:
    origins = _link_origins_at_zero(h5.urdf)
    tops = []
    for name, link in _links(h5.urdf).items():
        for col in link.findall("collision"):
            origin, geometry = col.find("origin"), col.find("geometry")
            assert origin is not None and geometry is not None
            tops.append(origins[name][2] + _vec(origin.get("xyz"))[2] + _half_height(geometry))
    soles = [origins[c][2] for c in h5.contacts if h5.contacts[c].limb.endswith("leg")]
    assert len(soles) == 2 and soles[0] == pytest.approx(soles[1])
    assert max(tops) - min(soles) == pytest.approx(1.30, abs=1e-9)


def test_mass_dof_and_heavy_legs(h5: Robot) -> None:
    links = _links(h5.urdf)
    mass = {n: float(_sub(e, "inertial/mass").get("value", "nan")) for n, e in links.items()}
    total = sum(mass.values())
    assert total == pytest.approx(33.0, abs=1e-3)
    assert h5.mass == pytest.approx(total, abs=1e-12)
    moving = [j for j in _joints(h5.urdf) if j.get("type") != "fixed"]
    assert len(moving) == 30
    assert h5.model.nv - 6 == 30 and h5.model.nq - 7 == 30
    children = {j.get("name"): _sub(j, "child").get("link") for j in moving}
    legs = [limb for limb in h5.limbs.values() if limb.name.endswith("leg")]
    assert len(legs) == 2
    leg_mass = sum(mass[children[j]] for limb in legs for j in limb.joints)
    assert leg_mass / total >= 0.35


@pytest.mark.parametrize("which", ["h5", "second_humanoid"])
def test_inertias_match_the_shapes(which: str, request: pytest.FixtureRequest) -> None:
    robot: Robot = request.getfixturevalue(which)
    checked = 0
    for name, link in _links(robot.urdf).items():
        inertial = link.find("inertial")
        assert inertial is not None, f"link {name} has no <inertial>"
        m = float(_sub(inertial, "mass").get("value", "nan"))
        tensor = inertial.find("inertia")
        assert tensor is not None
        value = {k: float(v) for k, v in tensor.attrib.items()}
        assert value["ixy"] == value["ixz"] == value["iyz"] == 0.0
        col = link.find("collision")
        if col is None:  # frame-only link (sole, palm): negligible mass
            assert m <= 1e-6 and max(value.values()) <= 1e-12
            continue
        geometry = col.find("geometry")
        assert geometry is not None
        for tag in ("collision", "visual"):
            elem = link.find(f"{tag}/origin")
            assert elem is not None
            assert np.allclose(_vec(elem.get("xyz")), _vec(_sub(inertial, "origin").get("xyz")))
        box, cyl = geometry.find("box"), geometry.find("cylinder")
        if box is not None:
            a, b, c = _vec(box.get("size"))
            expect = m / 12.0 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])
        else:
            assert cyl is not None
            r, h = float(cyl.get("radius", "nan")), float(cyl.get("length", "nan"))
            side = m * (3 * r * r + h * h) / 12.0
            expect = np.array([side, side, m * r * r / 2.0])
        got = np.array([value["ixx"], value["iyy"], value["izz"]])
        np.testing.assert_allclose(got, expect, rtol=1e-7, err_msg=f"link {name}")
        checked += 1
    assert checked >= 30


def test_every_joint_has_limits_and_pinocchio_loads_them(h5: Robot) -> None:
    model = pin.buildModelFromUrdf(str(URDF), pin.JointModelFreeFlyer())
    assert model.nq == 37 and model.nv == 36
    assert model.names[1] == "root_joint"
    assert tuple(model.names[2:]) == h5.joint_names and len(h5.joint_names) == 30
    for j in _joints(h5.urdf):
        if j.get("type") == "fixed":
            continue
        name = j.get("name", "")
        limit = j.find("limit")
        assert limit is not None, f"joint {name} has no <limit>"
        lower, upper = float(limit.get("lower", "nan")), float(limit.get("upper", "nan"))
        velocity, effort = float(limit.get("velocity", "0")), float(limit.get("effort", "0"))
        assert lower < upper and velocity > 0.0 and effort > 0.0, name
        jm = model.joints[model.getJointId(name)]
        assert model.lowerPositionLimit[jm.idx_q] == pytest.approx(lower)
        assert model.upperPositionLimit[jm.idx_q] == pytest.approx(upper)
        assert model.velocityLimit[jm.idx_v] == pytest.approx(velocity)
        assert model.effortLimit[jm.idx_v] == pytest.approx(effort)


def test_second_humanoid_shares_no_name_and_differs(h5: Robot, second_humanoid: Robot) -> None:
    assert not urdf_names(second_humanoid.urdf) & urdf_names(h5.urdf)
    assert second_humanoid.torso == "Pelvis" and "LeftFoot" in second_humanoid.contacts
    assert second_humanoid.limbs["left_leg"].joints[0] == "LeftHipYaw"
    assert abs(second_humanoid.mass - h5.mass) > 10.0
    assert second_humanoid.limbs["left_leg"].upper_length != h5.limbs["left_leg"].upper_length


def test_cli_robot_json(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["robot", "--json"]) == 0
    facts = json.loads(capsys.readouterr().out)
    path = Path(facts["urdf"])
    assert path.is_absolute() and path.is_file() and path.samefile(URDF)
    assert facts["mass_kg"] == pytest.approx(33.0, abs=1e-3)
    assert facts["dof"] == 30
    assert facts["height_m"] == pytest.approx(1.30, abs=1e-6)
