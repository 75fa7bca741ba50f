"""Render a report page in headless Chromium (Debian package `chromium`) to a PNG, and check
that the picture is not blank. Used by the test suite and to make docs/report_screenshot.png:

    python -m reports.screenshot results/quad_electric/report.html docs/report_screenshot.png

Chromium runs with no network, no GPU, no sandbox (root in containers) and a throw-away profile.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
from PIL import Image

BROWSERS = ("chromium", "chromium-browser", "google-chrome")
MIN_DISTINCT_COLOURS = 64  # a rendered report has text, tables and plots: far more colours
MIN_STD = 10.0  # grey-level standard deviation [0..255] of a page with content


class ScreenshotError(RuntimeError):
    """Chromium is missing, failed, or wrote no picture."""


def find_browser() -> str | None:
    """Path of the first Chromium-like browser on PATH, or None."""
    return next((p for p in map(shutil.which, BROWSERS) if p), None)


def _run_browser(args: list[str], timeout_s: float) -> subprocess.CompletedProcess:
    """Run headless Chromium with a throw-away profile, no network and no GPU."""
    browser = find_browser()
    if browser is None:
        raise ScreenshotError("no chromium on PATH (apt-get install -y chromium)")
    with tempfile.TemporaryDirectory() as profile:
        cmd = [
            browser,
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-background-networking",
            "--disable-component-update",
            "--no-first-run",
            "--hide-scrollbars",
            f"--user-data-dir={profile}",
            *args,
        ]
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s)
    if proc.returncode != 0:
        raise ScreenshotError(f"{browser} exited {proc.returncode}: {proc.stderr.strip()[-500:]}")
    return proc


def rendered_dom(
    html_path: str | Path, fragment: str = "", timeout_s: float = 60.0, budget_ms: int = 10000
) -> str:
    """The page's DOM after its scripts ran, opened at ``#fragment`` if given; ``budget_ms`` of
    virtual time lets promises (the tree view's decompression) settle before the dump."""
    url = Path(html_path).resolve().as_uri() + (f"#{fragment}" if fragment else "")
    args = [f"--virtual-time-budget={budget_ms}", "--dump-dom", url]
    return _run_browser(args, timeout_s).stdout


def screenshot(
    html_path: str | Path,
    png_path: str | Path,
    width: int = 1400,
    height: int = 4000,
    timeout_s: float = 120.0,
    fragment: str = "",
) -> Path:
    """Render ``html_path`` (a file on disk, at ``#fragment`` if given) at ``width`` x ``height``
    px into ``png_path``."""
    html_path, png_path = Path(html_path).resolve(), Path(png_path).resolve()
    png_path.parent.mkdir(parents=True, exist_ok=True)
    png_path.unlink(missing_ok=True)  # a stale picture must not pass for a new one
    url = html_path.as_uri() + (f"#{fragment}" if fragment else "")
    args = [
        f"--screenshot={png_path}",
        f"--window-size={width},{height}",
        "--virtual-time-budget=10000",
        url,
    ]
    _run_browser(args, timeout_s)
    if not png_path.is_file():
        raise ScreenshotError(f"the browser wrote no {png_path}")
    return png_path


def picture_stats(png_path: str | Path) -> dict[str, float]:
    """Size, grey-level standard deviation and number of distinct RGB colours of a PNG."""
    rgb = np.asarray(Image.open(png_path).convert("RGB"))
    flat = rgb.reshape(-1, 3).astype(np.uint32)
    codes = (flat[:, 0] << 16) | (flat[:, 1] << 8) | flat[:, 2]
    return {
        "width": rgb.shape[1],
        "height": rgb.shape[0],
        "std": float(rgb.mean(axis=2).std()),
        "colours": int(np.unique(codes).size),
    }


def is_blank(stats: dict[str, float]) -> bool:
    return stats["std"] < MIN_STD or stats["colours"] < MIN_DISTINCT_COLOURS


def main(argv: list[str]) -> int:
    if len(argv) not in (1, 2):
        print("usage: python -m reports.screenshot REPORT.html [OUT.png]", file=sys.stderr)
        return 2
    out = Path(argv[1]) if len(argv) == 2 else Path(argv[0]).with_suffix(".png")
    try:
        stats = picture_stats(screenshot(argv[0], out))
    except (ScreenshotError, subprocess.TimeoutExpired) as err:
        print(f"screenshot: {err}", file=sys.stderr)
        return 1
    print(
        f"{out}: {stats['width']}x{stats['height']} px, "
        f"grey std {stats['std']:.1f}, {stats['colours']} colours"
    )
    return 1 if is_blank(stats) else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
