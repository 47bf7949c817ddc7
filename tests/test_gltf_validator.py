"""The glTF files animkit writes pass the Khronos glTF validator (run with Node.js)."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pytest

import animkit

VALIDATOR = Path(__file__).resolve().parent.parent / "build/npm/node_modules/gltf-validator"
NODE = shutil.which("node")
pytestmark = pytest.mark.skipif(
    NODE is None or not VALIDATOR.exists(),
    reason="needs node and the Khronos gltf-validator (make test installs it with npm)",
)

SCRIPT = """
const v = require(process.argv[1]); const fs = require('fs');
(async () => { const out = [];
  for (const f of process.argv.slice(2)) {
    const r = await v.validateBytes(new Uint8Array(fs.readFileSync(f)));
    out.push({file: f, errors: r.issues.numErrors, warnings: r.issues.numWarnings,
              first: r.issues.messages.filter(m => m.severity <= 1).slice(0, 3)});
  }
  console.log(JSON.stringify(out)); })();
"""


def validate(paths):
    res = subprocess.run(
        [NODE, "-e", SCRIPT, str(VALIDATOR), *map(str, paths)],
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    )
    return json.loads(res.stdout)


def test_written_files_are_valid(shared_data, tmp_path):
    paths = []
    for name, obj in (
        ("human.glb", animkit.load("builtin:character")),
        ("rigid.gltf", animkit.load("builtin:rigid")),
        ("walk.glb", animkit.load("builtin:walk")),
        ("fox.glb", animkit.load(shared_data / "gltf/khronos_via_bevy/Fox.glb")),
        ("cmu.glb", animkit.load(shared_data / "bvh/cmu_cgspeed_fairmotion/01_01.bvh")),
    ):
        p = tmp_path / name
        animkit.save(obj, p)
        paths.append(p)
    for r in validate(paths):
        assert r["errors"] == 0 and r["warnings"] == 0, r
