"""Headless Chromium for the viewer's tests and screenshots (Debian's ``chromium`` driven by
Playwright; no browser download). Software WebGL through SwiftShader."""

from __future__ import annotations

import shutil

__all__ = ["CHROMIUM_ARGS", "chromium_path", "launch_chromium"]

#: No sandbox (root in CI), software WebGL, and no background traffic to outside hosts.
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-dev-shm-usage",
]


def chromium_path() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser")


def launch_chromium(playwright):
    """A headless browser from a ``sync_playwright()`` context."""
    path = chromium_path() or "/usr/bin/chromium"
    return playwright.chromium.launch(executable_path=path, headless=True, args=CHROMIUM_ARGS)
