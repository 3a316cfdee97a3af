"""Keep PyBullet's banners and warnings, which its C code prints on stdout, off stdout."""

from __future__ import annotations

import ctypes
import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager

_LIBC = ctypes.CDLL(None)


@contextmanager
def stdout_to_stderr() -> Iterator[None]:
    """Redirect the process's stdout file descriptor to stderr for the duration of the block.

    PyBullet writes from C (``printf``), beneath ``sys.stdout``; redirecting descriptor 1 (and
    flushing the C library's buffer before restoring it) keeps machine-readable output such as the
    CLI's JSON clean, while the messages stay visible on stderr.
    """
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        os.dup2(2, 1)
        yield
    finally:
        _LIBC.fflush(None)
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)
