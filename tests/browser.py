"""Headless-Chromium screenshots of local HTML pages, for the viewer tests.

Software WebGL (SwiftShader) so it runs without a GPU; a fresh profile per shot; no network.
"""

from __future__ import annotations

import shutil
import subprocess
import tempfile
from pathlib import Path

CHROMIUM_CANDIDATES = ("/usr/bin/chromium", "/usr/bin/chromium-browser")


def chromium_path() -> str | None:
    """Path of a Chromium binary, or None when none is installed."""
    for candidate in CHROMIUM_CANDIDATES:
        if Path(candidate).is_file():
            return candidate
    return shutil.which("chromium")


#: Flags of every run: headless, software WebGL (SwiftShader), no background network traffic.
_COMMON_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--enable-unsafe-swiftshader",
    "--use-angle=swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
)


def _run_chromium(url: str, flags: list[str], timeout: float) -> subprocess.CompletedProcess[bytes]:
    """Run headless Chromium on ``url`` with a fresh profile, the common flags and ``flags``."""
    binary = chromium_path()
    if binary is None:
        raise FileNotFoundError("no chromium binary: apt-get install -y chromium")
    with tempfile.TemporaryDirectory(prefix="ftsmc-chromium-") as profile:
        args = [binary, *_COMMON_FLAGS, f"--user-data-dir={profile}", *flags, url]
        return subprocess.run(args, capture_output=True, timeout=timeout, check=False)


def screenshot(
    url: str,
    out: Path,
    size: tuple[int, int] = (800, 600),
    budget_ms: int = 3000,
    timeout: float = 180.0,
) -> Path:
    """Load ``url`` in headless Chromium and save a PNG of the window to ``out``.

    ``budget_ms`` is Chromium's virtual time budget: how long the page may run (timers,
    animation frames) before the shot.
    """
    out = Path(out)
    flags = [
        "--hide-scrollbars",
        f"--window-size={size[0]},{size[1]}",
        f"--virtual-time-budget={budget_ms}",
        f"--screenshot={out}",
    ]
    proc = _run_chromium(url, flags, timeout)
    if not out.is_file():
        raise RuntimeError(
            f"chromium wrote no screenshot (exit {proc.returncode}):\n"
            + proc.stderr.decode(errors="replace")[-2000:]
        )
    return out


def dump_dom(
    url: str, budget_ms: int = 3000, timeout: float = 180.0, size: tuple[int, int] = (400, 300)
) -> str:
    """Load ``url`` in headless Chromium, in a window of ``size`` pixels (width, height), and
    return the DOM (HTML text) after ``budget_ms``."""
    flags = [
        f"--window-size={size[0]},{size[1]}",
        f"--virtual-time-budget={budget_ms}",
        "--dump-dom",
    ]
    proc = _run_chromium(url, flags, timeout)
    if proc.returncode != 0:
        raise RuntimeError(
            f"chromium --dump-dom failed (exit {proc.returncode}):\n"
            + proc.stderr.decode(errors="replace")[-2000:]
        )
    return proc.stdout.decode(errors="replace")
