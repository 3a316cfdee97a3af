"""The built-in motion files: ``motions/*.yaml`` of the repository, installed as ``h5gym_motions``.

Looked up by name (the file stem: ``walk``, ``squat``...) by the environments, the cache and the
``h5gym demo`` command. Formerly :mod:`h5gym.motions` (``builtin_motions``, ``motion_path``), which
remains as an alias.
"""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path

from h5gym.errors import MotionSpecError

#: The installed data package that holds the built-in motion files.
BUILTIN_MOTION_FILES_PACKAGE = "h5gym_motions"


def builtin_motion_files() -> dict[str, Path]:
    """Built-in motion files by name (the file stem: ``walk``, ``squat``...)."""
    root = Path(str(files(BUILTIN_MOTION_FILES_PACKAGE)))
    return {p.stem: p for p in sorted(root.glob("*.yaml"))}


def motion_file_path(name_or_path: str | Path) -> Path:
    """The file of a built-in motion name, or the given path if it is a file."""
    path = Path(name_or_path)
    if path.is_file():
        return path
    motions = builtin_motion_files()
    if str(name_or_path) in motions:
        return motions[str(name_or_path)]
    raise MotionSpecError(f"no motion file {str(name_or_path)!r}; built-in motions: {', '.join(motions)}")
