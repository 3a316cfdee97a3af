"""A picture of a viewer page taken by headless Chromium (for tests and the docs' pictures).

Chromium renders the page's WebGL on the CPU (SwiftShader) and writes a PNG once the page has
had ``budget_ms`` of virtual time to connect and draw. Debian's package: ``apt-get install
chromium``.
"""

from __future__ import annotations

import shutil
import subprocess
import tempfile
from pathlib import Path


def chromium_path() -> str | None:
    """The Chromium executable on PATH, or None."""
    return shutil.which("chromium") or shutil.which("chromium-browser")


def screenshot(
    url: str, path: str | Path, size: tuple[int, int] = (1200, 800), budget_ms: int = 15000
) -> Path:
    """Write a PNG of the page at ``url``, ``size`` (width, height) pixels, to ``path``.

    Raises:
        FileNotFoundError: Chromium is not installed.
        subprocess.CalledProcessError: Chromium failed (its output is in the exception).
    """
    browser = chromium_path()
    if browser is None:
        raise FileNotFoundError("Chromium is not installed (Debian: apt-get install chromium)")
    path = Path(path)
    with tempfile.TemporaryDirectory() as profile:
        subprocess.run(
            [
                browser,
                "--headless=new",
                "--no-sandbox",  # as root (CI) Chromium refuses its sandbox
                "--use-angle=swiftshader",
                "--enable-unsafe-swiftshader",
                f"--user-data-dir={profile}",
                f"--window-size={size[0]},{size[1]}",
                f"--virtual-time-budget={budget_ms}",
                f"--screenshot={path}",
                url,
            ],
            check=True,
            capture_output=True,
            timeout=120 + budget_ms / 1000,
        )
    return path
