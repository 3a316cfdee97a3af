"""The old name of :mod:`h5gym.motion.builtin_files` (the built-in motion files); kept as an alias.

``builtin_motions`` is :func:`~h5gym.motion.builtin_files.builtin_motion_files` and ``motion_path``
is :func:`~h5gym.motion.builtin_files.motion_file_path`. New code imports from
:mod:`h5gym.motion.builtin_files` (or :mod:`h5gym.motion`).
"""

from __future__ import annotations

from h5gym.motion.builtin_files import builtin_motion_files, motion_file_path

#: Old name of :func:`h5gym.motion.builtin_files.builtin_motion_files`.
builtin_motions = builtin_motion_files
#: Old name of :func:`h5gym.motion.builtin_files.motion_file_path`.
motion_path = motion_file_path

__all__ = ["builtin_motion_files", "builtin_motions", "motion_file_path", "motion_path"]
