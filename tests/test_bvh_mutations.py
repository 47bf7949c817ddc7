"""Hostile input: mutated versions of real BVH files either load correctly or raise animkit's own
ParseError with a line number. Nothing hangs and nothing else escapes."""

from __future__ import annotations

import re
import signal
import warnings

import numpy as np
import pytest

from animkit import Motion, ParseError
from animkit.io.bvh import parse_bvh

SOURCES = (
    "bvh/fairmotion_synthetic/sinusoidal.bvh",
    "bvh/bvh-toolbox/walk01.bvh",
    "bvh/bandai_namco/dataset-1_dash_normal_001.bvh",
    "bvh/lafan1_resolved/Geno_bind.bvh",
    "bvh/mocapbank_via_bvh-python/test_mocapbank.bvh",
    "bvh/makehuman/dance1.bvh",
)
PER_SOURCE = 60  # 6 x 60 = 360 mutants

_TOKEN = re.compile(rb"\S+")


def _mutate(data: bytes, rng: np.random.Generator) -> tuple[str, bytes]:
    kind = rng.integers(0, 12)
    toks = [m.span() for m in _TOKEN.finditer(data)]
    a, b = toks[rng.integers(len(toks))]
    if kind == 0:  # truncate anywhere
        return "truncate", data[: rng.integers(0, len(data))]
    if kind == 1:  # delete a token
        return "delete token", data[:a] + data[b:]
    if kind == 2:  # duplicate a token
        return "duplicate token", data[:b] + b" " + data[a:b] + data[b:]
    if kind == 3:  # garbage bytes
        junk = rng.integers(0, 256, rng.integers(1, 12)).astype(np.uint8).tobytes()
        return "garbage", data[:a] + junk + data[a:]
    if kind == 4:  # special numbers
        val = [b"nan", b"inf", b"-inf", b"1e400", b"1e300", b"-1e308", b"NaN", b"9" * 400][
            rng.integers(8)
        ]
        return "number " + val[:10].decode(), data[:a] + val + data[b:]
    if kind == 5:  # wrong channel count
        m = list(re.finditer(rb"CHANNELS\s+(\d)", data))
        if m:
            mm = m[rng.integers(len(m))]
            n = int(mm.group(1)) + int(rng.choice([-2, -1, 1, 2, 5]))
            return "channel count", data[: mm.start(1)] + str(n).encode() + data[mm.end(1) :]
        return "delete token", data[:a] + data[b:]
    if kind == 6:  # remove a brace
        braces = [m.start() for m in re.finditer(rb"[{}]", data)]
        i = braces[rng.integers(len(braces))]
        return "brace", data[:i] + data[i + 1 :]
    if kind == 7:  # swap two lines
        lines = data.split(b"\n")
        i, j = rng.integers(0, len(lines), 2)
        lines[i], lines[j] = lines[j], lines[i]
        return "swap lines", b"\n".join(lines)
    if kind == 8:  # empty / whitespace
        return "empty", [b"", b"\n\n", b"  \t "][rng.integers(3)]
    if kind == 9:  # binary file
        return "binary", rng.integers(0, 256, rng.integers(1, 4000)).astype(np.uint8).tobytes()
    if kind == 10:  # frames header lies
        return "frames header", re.sub(
            rb"Frames:\s*\d+", b"Frames: " + str(rng.integers(0, 10**6)).encode(), data
        )
    # kind 11: delete a whole line
    lines = data.split(b"\n")
    del lines[rng.integers(len(lines))]
    return "delete line", b"\n".join(lines)


class _Timeout(Exception):
    pass


def _alarm(signum, frame):
    raise _Timeout


@pytest.mark.parametrize("rel", SOURCES, ids=lambda r: r.rsplit("/", 1)[-1])
def test_mutants_load_or_raise_parse_error(shared_data, rel):
    data = (shared_data / rel).read_bytes()
    rng = np.random.default_rng(1000 + SOURCES.index(rel))  # fixed per file, every run
    outcomes = {"loaded": 0, "rejected": 0}
    old = signal.signal(signal.SIGALRM, _alarm)
    try:
        for k in range(PER_SOURCE):
            what, mutant = _mutate(data, rng)
            signal.alarm(10)  # a hang fails the test instead of blocking it
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    m = parse_bvh(mutant, "mutant.bvh")
            except ParseError as exc:
                assert exc.line is not None and exc.line >= 1, f"{what}: no line in {exc}"
                assert exc.path == "mutant.bvh"
                outcomes["rejected"] += 1
            except _Timeout:
                pytest.fail(f"mutant {k} ({what}) of {rel} hung")
            except Exception as exc:  # anything else is a bug
                pytest.fail(f"mutant {k} ({what}) of {rel} raised {type(exc).__name__}: {exc}")
            else:
                assert isinstance(m, Motion)
                assert np.all(np.isfinite(m.rotations)) and np.all(np.isfinite(m.root_positions))
                assert m.rotations.shape[1] == len(m.skeleton)
                outcomes["loaded"] += 1
            finally:
                signal.alarm(0)
    finally:
        signal.signal(signal.SIGALRM, old)
    assert outcomes["rejected"] > 0
