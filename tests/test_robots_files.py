"""Robot files: every bad case is one line naming the file and the missing piece; package:// meshes
resolve through package_dirs: or H5GYM_PACKAGE_PATH; limbs are found by role, whatever their names."""

from __future__ import annotations

import shutil
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from short_motions import SHORT_WALK

from h5gym.cli import main
from h5gym.cli.robot import robot_facts
from h5gym.errors import RobotDescriptionError
from h5gym.motion import build_motion, load_motion
from h5gym.robots import BUILTIN, load_robot, urdf_path
from h5gym.robots.urdf import PACKAGE_PATH_ENV
from h5gym.sim.world import H5World

#: H5's head: a box of these extents (m) centred this far above the head link's origin.
HEAD_SIZE, HEAD_CENTRE = (0.14, 0.12, 0.12), (0.0, 0.0, 0.06)


def _h5_file() -> dict[str, Any]:
    return yaml.safe_load(BUILTIN["h5"].read_text())


def _write(folder: Path, data: dict[str, Any], urdf: str | None = None, name: str = "robot.yaml") -> Path:
    """A robot file in ``folder`` with H5's URDF beside it (or the URDF text ``urdf``)."""
    folder.mkdir(parents=True, exist_ok=True)
    if urdf is None:
        shutil.copy(urdf_path("h5"), folder / "h5.urdf")
    else:
        (folder / "h5.urdf").write_text(urdf)
    path = folder / name
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def _error(path: Path) -> str:
    with pytest.raises(RobotDescriptionError) as info:
        load_robot(path)
    return str(info.value)


def test_missing_bend_names_the_limb(tmp_path: Path) -> None:
    data = _h5_file()
    del data["limbs"]["right_arm"]["bend"]
    path = _write(tmp_path, data)
    assert _error(path) == f"{path}: limbs: right_arm: missing field 'bend' (+1 (knee) or -1 (elbow))"


def test_contact_size_must_be_two_lengths(tmp_path: Path) -> None:
    data = _h5_file()
    data["contacts"]["l_sole"]["size"] = 0.2
    path = _write(tmp_path, data)
    assert _error(path) == (
        f"{path}: contacts: l_sole: size: expected two positive lengths [x, y] in m (the patch's extents), "
        "got 0.2"
    )


def test_a_leg_with_five_joints(tmp_path: Path) -> None:
    data = _h5_file()
    data["limbs"]["left_leg"]["joints"] = data["limbs"]["left_leg"]["joints"][:5]
    path = _write(tmp_path, data)
    assert _error(path) == f"{path}: limbs: left_leg: needs 6 joints (a full pose of its end effector), got 5"


def test_a_sole_frame_that_does_not_exist(tmp_path: Path) -> None:
    data = _h5_file()
    data["limbs"]["left_leg"]["end_effector"] = "l_foot"
    path = _write(tmp_path, data)
    assert _error(path) == (
        f"{path}: limbs: left_leg: end_effector: no frame 'l_foot' in the URDF (add it under frames: of the "
        "robot file)"
    )


def test_unknown_field_and_unknown_role(tmp_path: Path) -> None:
    data = _h5_file()
    data["standng"] = data.pop("standing")
    path = _write(tmp_path / "a", data)
    assert _error(path) == f"{path}: unknown field 'standng'; did you mean standing?"
    data = _h5_file()
    data["limbs"]["left_leg"]["role"] = "left_lg"
    path = _write(tmp_path / "b", data)
    assert _error(path) == f"{path}: limbs: left_leg: role: unknown role 'left_lg'; did you mean left_leg?"


def _renamed_legs(role: bool) -> dict[str, Any]:
    data = _h5_file()
    limbs = data["limbs"]
    data["limbs"] = {("LeftLeg" if k == "left_leg" else k): v for k, v in limbs.items()}
    if role:
        data["limbs"]["LeftLeg"]["role"] = "left_leg"
    return data


def _walk_for(folder: Path, robot_file: Path) -> Path:
    motion = folder / "walk.yaml"
    motion.write_text(yaml.safe_dump({**SHORT_WALK, "robot": robot_file.name}))
    return motion


def test_a_missing_role_is_one_line_naming_the_role_and_the_robot_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    robot_file = _write(tmp_path, _renamed_legs(role=False))
    motion = _walk_for(tmp_path, robot_file)
    assert main(["validate", str(motion)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert err.endswith(
        f"{robot_file}: no limb has the role 'left_leg' (roles here: left_arm, right_leg, right_arm); "
        "name a limb left_leg or give it 'role: left_leg'"
    )


def test_plugins_find_limbs_by_role_whatever_their_names(tmp_path: Path) -> None:
    robot_file = _write(tmp_path, _renamed_legs(role=True))
    wbt = build_motion(load_motion(_walk_for(tmp_path, robot_file)))
    assert set(wbt.end_effectors) == {"LeftLeg", "right_leg"}
    assert wbt.robot.limb_for("left_leg").name == "LeftLeg"


def _box_stl(size: tuple[float, float, float], centre: tuple[float, float, float]) -> str:
    """An ASCII STL of a box: 12 triangles, outward normals."""
    half = np.asarray(size) / 2.0
    c = np.asarray(centre)
    lines = ["solid box"]
    for axis in range(3):
        for sign in (-1.0, 1.0):
            u, v = (axis + 1) % 3, (axis + 2) % 3
            corners = []
            for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                p = np.zeros(3)
                p[axis], p[u], p[v] = sign * half[axis], a * half[u], b * half[v]
                corners.append(c + p)
            normal = np.zeros(3)
            normal[axis] = sign
            tris = ((0, 1, 2), (0, 2, 3)) if sign > 0 else ((0, 2, 1), (0, 3, 2))
            for tri in tris:
                lines.append(f"facet normal {normal[0]} {normal[1]} {normal[2]}\nouter loop")
                lines += [f"vertex {corners[i][0]:.9g} {corners[i][1]:.9g} {corners[i][2]:.9g}" for i in tri]
                lines.append("endloop\nendfacet")
    return "\n".join([*lines, "endsolid box"]) + "\n"


def _mesh_head_urdf(reference: str) -> str:
    """H5's URDF with the head's visual and collision box replaced by a mesh named ``reference``."""
    root = ET.fromstring(urdf_path("h5").read_text())
    head = next(link for link in root.iter("link") if link.get("name") == "head_link")
    for tag in ("visual", "collision"):
        element = head.find(tag)
        assert element is not None
        origin, geometry = element.find("origin"), element.find("geometry")
        assert origin is not None and geometry is not None
        origin.set("xyz", "0 0 0")
        geometry.clear()
        ET.SubElement(geometry, "mesh", filename=reference)
    return ET.tostring(root, encoding="unicode")


def _package(folder: Path) -> Path:
    """A package folder holding the package ``headpkg`` with the head box as an STL mesh."""
    mesh = folder / "headpkg" / "meshes" / "head.stl"
    mesh.parent.mkdir(parents=True)
    mesh.write_text(_box_stl(HEAD_SIZE, HEAD_CENTRE))
    return folder


def test_package_meshes_resolve_through_the_robot_file(tmp_path: Path) -> None:
    packages = _package(tmp_path / "pkgs")
    data = {**_h5_file(), "package_dirs": ["../pkgs"]}
    path = _write(tmp_path / "robot", data, _mesh_head_urdf("package://headpkg/meshes/head.stl"))
    robot = load_robot(path)
    assert str(packages / "headpkg" / "meshes" / "head.stl") in robot.urdf
    facts = robot_facts(str(path))
    assert facts["height_from"] == "collision"
    assert facts["height_m"] == pytest.approx(robot_facts("h5")["height_m"], abs=1e-9)  # the same box
    with H5World(robot) as world:
        assert world.mass == pytest.approx(robot.mass, rel=1e-9)


def test_package_meshes_resolve_through_the_environment(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    packages = _package(tmp_path / "pkgs")
    path = _write(tmp_path / "robot", _h5_file(), _mesh_head_urdf("package://headpkg/meshes/head.stl"))
    monkeypatch.setenv(PACKAGE_PATH_ENV, str(packages))
    assert str(packages / "headpkg" / "meshes" / "head.stl") in load_robot(path).urdf


def test_a_missing_mesh_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = _write(
        tmp_path, {**_h5_file(), "package_dirs": ["."]}, _mesh_head_urdf("package://nopkg/head.stl")
    )
    assert main(["robot", "--robot", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (
        f"h5gym robot: error: {path}: {tmp_path / 'h5.urdf'}: link head_link: mesh: package://nopkg/head.stl "
        f"not found in the package folders ({tmp_path}); add its folder to package_dirs: in the robot file "
        f"or to ${PACKAGE_PATH_ENV}"
    )


def test_a_missing_relative_mesh_and_a_missing_urdf(tmp_path: Path) -> None:
    path = _write(tmp_path / "a", _h5_file(), _mesh_head_urdf("meshes/head.stl"))
    assert _error(path) == (
        f"{path}: {tmp_path / 'a' / 'h5.urdf'}: link head_link: mesh: meshes/head.stl not found "
        f"(looked for {tmp_path / 'a' / 'meshes' / 'head.stl'})"
    )
    path = _write(tmp_path / "b", {**_h5_file(), "urdf": "package://nopkg/robot.urdf"})
    assert _error(path).startswith(
        f"{path}: urdf: package://nopkg/robot.urdf not found in the package folders"
    )


def test_a_package_dir_in_a_missing_python_distribution(tmp_path: Path) -> None:
    path = _write(tmp_path, {**_h5_file(), "package_dirs": ["dist:no-such-dist-of-h5gym/share"]})
    assert _error(path) == (
        f"{path}: package_dirs: the Python package 'no-such-dist-of-h5gym' is not installed "
        "(pip install no-such-dist-of-h5gym)"
    )


def test_frames_are_links_in_both_engines(tmp_path: Path) -> None:
    data = _h5_file()
    data["frames"] = {"l_toe": {"parent": "l_leg6_link", "xyz": [0.13, 0.0, -0.08]}}
    data["limbs"]["left_leg"]["end_effector"] = "l_toe"
    data["contacts"]["l_toe"] = data["contacts"].pop("l_sole")
    path = _write(tmp_path / "a", data)
    robot = load_robot(path)
    np.testing.assert_allclose(robot.limbs["left_leg"].end_position, [0.13, 0.0, -0.08])
    with H5World(robot) as world:
        assert "l_toe" in world.contact_names
    data["frames"] = {"l_toe": {"parent": "no_link", "xyz": [0.0, 0.0, 0.0]}}
    path = _write(tmp_path / "b", data)
    assert _error(path) == f"{path}: frames: l_toe: parent link 'no_link' is not in h5.urdf"


def test_the_height_comes_from_the_visual_geometry_without_collision_shapes(tmp_path: Path) -> None:
    root = ET.fromstring(urdf_path("h5").read_text())
    for link in root.iter("link"):
        for collision in link.findall("collision"):
            link.remove(collision)
    path = _write(tmp_path, _h5_file(), ET.tostring(root, encoding="unicode"))
    facts = robot_facts(str(path))
    assert facts["height_from"] == "visual"
    assert facts["height_m"] == pytest.approx(robot_facts("h5")["height_m"], abs=1e-9)  # H5's are the same
