"""The URDF both engines load: mesh paths made absolute, the robot file's extra frames added.

A robot file names its URDF by a path relative to the robot file or by a ``package://PKG/...`` URL,
and the URDF names its meshes the same ways. :func:`prepared_urdf` resolves every one of them to
an absolute path, through the package folders of the robot file (``package_dirs:``) and of the
environment variable ``H5GYM_PACKAGE_PATH``, so that Pinocchio and PyBullet read the very same
text. It also gives every link without an ``<inertial>`` a negligible one (PyBullet would give it
1 kg, Pinocchio none), makes inertia tensors that no rigid body has valid (PyBullet would zero them,
Pinocchio keep them) and adds the robot file's ``frames:`` as massless links on fixed joints
(contact patches need a link in both engines). Each failure is one line naming the file and the
missing piece.

A package folder holds packages: ``package://example-robot-data/robots/x.urdf`` resolves to
``DIR/example-robot-data/robots/x.urdf`` for the first folder ``DIR`` where that file exists, as
in ROS and Pinocchio. A ``package_dirs:`` entry is a path (relative to the robot file, ``~`` and
``$VAR`` expanded) or ``dist:NAME/sub/path``, a folder inside the installed Python distribution
``NAME`` (e.g. ``dist:example-robot-data/cmeel.prefix/share``).
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from h5gym.errors import RobotDescriptionError

#: Environment variable with extra package folders (``os.pathsep``-separated), searched after the
#: robot file's ``package_dirs:``.
PACKAGE_PATH_ENV = "H5GYM_PACKAGE_PATH"
#: Mass (kg) and principal inertia (kg·m²) given to links without an ``<inertial>`` element and to
#: the robot file's frames: negligible, and the same in every engine.
FRAME_MASS_KG = 1e-6
FRAME_INERTIA = 1e-12
#: Share of the largest principal moment by which a repaired inertia clears the triangle inequality.
TRIANGLE_MARGIN = 1e-6
#: How to install the Python distributions the built-in robot files name.
INSTALL_HINTS = {"example-robot-data": "make setup-robots, or pip install 'h5gym[robots]'"}


def package_dirs(robot_file: Path, entries: object) -> list[Path]:
    """The package folders of a robot file's ``package_dirs:`` entries, then ``H5GYM_PACKAGE_PATH``'s.

    Raises:
        RobotDescriptionError: ``entries`` is not a list of strings, or names a Python distribution
            that is not installed (says how to install it).
    """
    if entries is None:
        entries = []
    if not isinstance(entries, list) or not all(isinstance(e, str) for e in entries):
        raise RobotDescriptionError(
            f"{robot_file}: package_dirs: expected a list of folders, got {entries!r}"
        )
    dirs = [_package_dir(robot_file, entry) for entry in entries]
    extra = os.environ.get(PACKAGE_PATH_ENV, "")
    dirs += [Path(d).expanduser() for d in extra.split(os.pathsep) if d]
    return dirs


def _package_dir(robot_file: Path, entry: str) -> Path:
    if entry.startswith("dist:"):
        name, _, sub = entry[len("dist:") :].partition("/")
        try:
            dist = metadata.distribution(name)
        except metadata.PackageNotFoundError:
            hint = INSTALL_HINTS.get(name, f"pip install {name}")
            raise RobotDescriptionError(
                f"{robot_file}: package_dirs: the Python package {name!r} is not installed ({hint})"
            ) from None
        return Path(str(dist.locate_file(sub)))
    return robot_file.parent / Path(os.path.expandvars(entry)).expanduser()


def resolve(reference: str, base: Path, dirs: Sequence[Path], where: str) -> Path:
    """The absolute path of a file reference: ``package://PKG/rest``, ``file://``, absolute or relative
    to ``base``.

    Raises:
        RobotDescriptionError: the file does not exist; names ``where``, the reference and the
            folders searched.
    """
    if reference.startswith("package://"):
        rest = reference[len("package://") :]
        for d in dirs:
            candidate = d / rest
            if candidate.is_file():
                return candidate.resolve()
        searched = ", ".join(str(d) for d in dirs) or "none"
        raise RobotDescriptionError(
            f"{where}: {reference} not found in the package folders ({searched}); "
            f"add its folder to package_dirs: in the robot file or to ${PACKAGE_PATH_ENV}"
        )
    path = Path(reference[len("file://") :] if reference.startswith("file://") else reference)
    path = path if path.is_absolute() else base / path
    if not path.is_file():
        raise RobotDescriptionError(f"{where}: {reference} not found (looked for {path})")
    return path.resolve()


def prepared_urdf(urdf_file: Path, dirs: Sequence[Path], frames: object = None) -> str:
    """The URDF text of ``urdf_file`` with absolute mesh paths, inertials on every link and ``frames``.

    Args:
        urdf_file: the URDF, an absolute path.
        dirs: package folders for ``package://`` mesh paths.
        frames: the robot file's ``frames:`` mapping, name -> ``{parent: LINK, xyz: [x, y, z] (m),
            rpy: [roll, pitch, yaw] (rad)}``, or None.

    Raises:
        RobotDescriptionError: the URDF is not XML, a mesh is missing, or a frame is malformed or
            hangs from a link the URDF does not have.
    """
    try:
        root = ET.fromstring(urdf_file.read_text())
    except (OSError, ET.ParseError) as exc:
        raise RobotDescriptionError(f"{urdf_file}: not a readable URDF: {exc}") from None
    if root.tag != "robot":
        raise RobotDescriptionError(
            f"{urdf_file}: not a URDF (the root element is <{root.tag}>, not <robot>)"
        )
    for link in root.iter("link"):
        for mesh in link.iter("mesh"):
            ref = mesh.get("filename", "")
            where = f"{urdf_file}: link {link.get('name')}: mesh"
            mesh.set("filename", str(resolve(ref, urdf_file.parent, dirs, where)))
        inertial = link.find("inertial")
        if inertial is None:
            link.insert(0, _inertial())
        else:
            _make_physical(inertial)
    _add_frames(root, frames, urdf_file)
    return ET.tostring(root, encoding="unicode") + "\n"


def _inertial() -> ET.Element:
    inertial = ET.Element("inertial")
    ET.SubElement(inertial, "origin", xyz="0 0 0", rpy="0 0 0")
    ET.SubElement(inertial, "mass", value=f"{FRAME_MASS_KG:g}")
    i = f"{FRAME_INERTIA:g}"
    ET.SubElement(inertial, "inertia", ixx=i, ixy="0", ixz="0", iyy=i, iyz="0", izz=i)
    return inertial


def _make_physical(inertial: ET.Element) -> None:
    """Raise the two smaller principal moments of an inertia that breaks the triangle inequality
    (I₃ > I₁ + I₂: no rigid body has it) by half the excess each (and ``TRIANGLE_MARGIN`` I₃, so that
    rounding keeps it valid): the nearest valid tensor with the same principal axes. PyBullet would
    zero such a tensor and Pinocchio keep it."""
    element = inertial.find("inertia")
    if element is None:
        return
    keys = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
    try:
        xx, xy, xz, yy, yz, zz = (float(element.get(k, "0")) for k in keys)
    except ValueError:
        return  # Pinocchio's parser reports the malformed number
    moments, axes = np.linalg.eigh(np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]]))
    excess = moments[2] - moments[0] - moments[1]
    if excess <= 0.0:
        return
    moments[:2] += 0.5 * excess + TRIANGLE_MARGIN * moments[2]
    fixed = axes @ np.diag(moments) @ axes.T
    for key, (i, j) in zip(keys, ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)), strict=True):
        element.set(key, repr(float(fixed[i, j])))


def _add_frames(root: ET.Element, frames: object, urdf_file: Path) -> None:
    if frames is None:
        return
    if not isinstance(frames, Mapping):
        raise RobotDescriptionError(
            f"frames: expected a mapping name -> {{parent, xyz, rpy}}, got {frames!r}"
        )
    links = {link.get("name") for link in root.iter("link")}
    for name, spec in frames.items():
        where = f"frames: {name}"
        if name in links:
            raise RobotDescriptionError(f"{where}: the URDF already has a link {name!r}")
        if not isinstance(spec, Mapping) or "parent" not in spec:
            raise RobotDescriptionError(f"{where}: expected {{parent: LINK, xyz: [x, y, z], rpy: [r, p, y]}}")
        unknown = sorted(set(spec) - {"parent", "xyz", "rpy"})
        if unknown:
            raise RobotDescriptionError(f"{where}: unknown field {unknown[0]!r} (fields: parent, xyz, rpy)")
        parent = spec["parent"]
        if parent not in links:
            raise RobotDescriptionError(f"{where}: parent link {parent!r} is not in {urdf_file.name}")
        xyz, rpy = (_triple(spec.get(k, [0.0, 0.0, 0.0]), f"{where}: {k}") for k in ("xyz", "rpy"))
        link = ET.SubElement(root, "link", name=str(name))
        link.append(_inertial())
        joint = ET.SubElement(root, "joint", name=f"{name}_fixed", type="fixed")
        ET.SubElement(joint, "parent", link=str(parent))
        ET.SubElement(joint, "child", link=str(name))
        ET.SubElement(joint, "origin", xyz=xyz, rpy=rpy)
        links.add(name)


def _triple(value: Any, where: str) -> str:
    if (
        not isinstance(value, list)
        or len(value) != 3
        or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)
    ):
        raise RobotDescriptionError(f"{where}: expected three numbers [x, y, z], got {value!r}")
    return " ".join(f"{float(v):.12g}" for v in value)
