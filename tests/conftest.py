"""Shared fixtures.

Real third-party data lives outside the repository in ``../shared/data`` (see its MANIFEST.md);
every test reads it through the ``shared_data`` fixture, which skips with a clear reason when
the folder is absent. Set ``ANIMKIT_SHARED_DATA`` to use another location.
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent

#: BVH files of the shared set (relative to shared/data), with their Blender reference names.
BVH_FILES = (
    "bvh/bandai_namco/dataset-1_dash_normal_001.bvh",
    "bvh/bandai_namco/dataset-1_kick_normal_001.bvh",
    "bvh/bandai_namco/dataset-1_run_normal_001.bvh",
    "bvh/bandai_namco/dataset-1_walk_normal_002.bvh",
    "bvh/bandai_namco/dataset-2_run_normal_001.bvh",
    "bvh/bandai_namco/dataset-2_wave-left-hand_active_011.bvh",
    "bvh/bvh-toolbox/walk01.bvh",
    "bvh/cmu_cgspeed_delfem2/jump.bvh",
    "bvh/cmu_cgspeed_delfem2/walk.bvh",
    "bvh/cmu_cgspeed_fairmotion/01_01.bvh",
    "bvh/fairmotion_synthetic/pfnn_hierarchy.bvh",
    "bvh/fairmotion_synthetic/sinusoidal.bvh",
    "bvh/fairmotion_synthetic/sinusoidal_2.bvh",
    "bvh/lafan1_resolved/Geno_bind.bvh",
    "bvh/lafan1_resolved/Geno_stance.bvh",
    "bvh/makehuman/dance1.bvh",
    "bvh/makehuman/tpose.bvh",
    "bvh/makehuman/walk1.bvh",
    "bvh/makehuman/zombieWalk1.bvh",
    "bvh/mixamo_via_bvh-python/test_freebvh.bvh",
    "bvh/mocapbank_via_bvh-python/test_mocapbank.bvh",
    "bvh/pymo/AV_8Walk_Meredith_HVHA_Rep1.bvh",
)


def _shared_root() -> Path | None:
    env = os.environ.get("ANIMKIT_SHARED_DATA")
    for cand in ([Path(env)] if env else []) + [REPO.parent / "shared" / "data"]:
        if (cand / "MANIFEST.md").is_file():
            return cand
    return None


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """The folder of real third-party test data (``../shared/data``)."""
    root = _shared_root()
    if root is None:
        pytest.skip(
            "shared test data not found: expected ../shared/data beside the repository "
            "(or set ANIMKIT_SHARED_DATA)"
        )
    return root


def stem(rel: str) -> str:
    return os.path.splitext(os.path.basename(rel))[0]


def free_port() -> int:
    """A free TCP port on 127.0.0.1 for a test server."""
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def make_viewer():
    """``make(files=(), **start_kwargs)``: a viewer in test mode (no loop thread unless
    ``threaded=True``), stopped after the test; an exception in an app fails the test."""
    from animkit.viewer import start

    made = []

    def make(files=(), **kw):
        kw.setdefault("threaded", False)
        v = start(list(files), port=free_port(), test_mode=True, **kw)
        made.append(v)
        return v

    yield make
    errors = [e for v in made for e in v.errors]
    for v in made:
        v.stop()
    assert errors == [], "".join(errors)  # an exception in an app fails the test


#: CSS that hides the headless browser's software-WebGL notice (it would cover the canvas)
HIDE_NOTICE = "[class*='mantine-Notification']{display:none !important}"


@contextlib.contextmanager
def browser_page(url: str, size: tuple[int, int] = (1400, 900)):
    """A Playwright page on Debian's chromium at ``url``, once the viewer's canvas and its
    time readout are there (the notice hidden); the browser closes after the block."""
    from playwright.sync_api import sync_playwright

    from animkit.viewer.browser import launch_chromium

    with sync_playwright() as p:
        b = launch_chromium(p)
        page = b.new_page(viewport={"width": size[0], "height": size[1]})
        page.goto(url)
        page.wait_for_selector("canvas[data-engine]", timeout=60_000)
        page.add_style_tag(content=HIDE_NOTICE)
        page.wait_for_function("document.body.innerText.includes('t = ')", timeout=60_000)
        yield page
        b.close()
