"""Checking an output path before the work that fills it (``h5gym generate -o``, ``--video``...).

A command calls :func:`check_output_path` on each file it will write before anything expensive,
so that a wrong suffix, a folder that is a file or a folder it may not write in is one line at
once, not a traceback after minutes of work. The check writes nothing: it probes the folder with
a temporary file (or, when the folder does not exist yet, the nearest existing ancestor with a
temporary folder) and removes it. The command then writes the file atomically (temporary file in
the same folder, then :func:`os.replace`), as :func:`~h5gym.trajfile.save_trajectory` does.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from h5gym.errors import OutputPathError


def _probe(folder: Path, existing: Path) -> None:
    """Create and remove a temporary entry: a file in ``folder`` when it exists, else a folder in
    ``existing``, its nearest existing ancestor (what creating the missing folders needs)."""
    if existing == folder:
        fd, tmp = tempfile.mkstemp(prefix=".h5gym-probe-", dir=folder)
        os.close(fd)
        os.unlink(tmp)
    else:
        os.rmdir(tempfile.mkdtemp(prefix=".h5gym-probe-", dir=existing))


def check_output_path(path: str | os.PathLike[str], suffixes: tuple[str, ...], flag: str) -> Path:
    """The output path ``path`` as a :class:`Path`, once it is known that the file can be written there.

    Missing folders are allowed (the writer creates them) when they can be created.

    Args:
        path: the output file as the user gave it.
        suffixes: the accepted endings, e.g. ``(".npz",)`` or ``(".mp4", ".gif")``; compared
            without regard to case.
        flag: the flag or argument that named the path, for the message (``-o/--output``).

    Raises:
        OutputPathError: the name does not end in one of ``suffixes``, the path is a folder, a
            folder on the way is a file, or the folder cannot be written in or created.
    """
    given = str(path)
    out = Path(path).expanduser()
    if not out.name.lower().endswith(tuple(s.lower() for s in suffixes)):
        raise OutputPathError(given, f"must end in {' or '.join(suffixes)}", flag=flag)
    if out.is_dir():
        raise OutputPathError(given, "is a folder, not a file", flag=flag)
    folder = out.parent
    blocking = next((p for p in (folder, *folder.parents) if p.exists() and not p.is_dir()), None)
    if blocking is not None:
        raise OutputPathError(given, f"{blocking} is a file, not a folder", flag=flag)
    existing = next(p for p in (folder, *folder.parents) if p.is_dir())
    try:
        _probe(folder, existing)
    except OSError as exc:
        verb = "write in" if existing == folder else "create folders in"
        raise OutputPathError(given, f"cannot {verb} {existing}: {exc.strerror}", flag=flag) from None
    return out
