"""No global state: objects pickle, and the library runs in worker processes."""

from __future__ import annotations

import multiprocessing as mp
import pickle

import numpy as np

import animkit
from animkit.io.bvh import parse_bvh
from test_bvh import SIMPLE


def test_pickle_round_trip_keeps_immutability():
    m = parse_bvh(SIMPLE, "simple.bvh")
    back = pickle.loads(pickle.dumps(m))
    assert np.array_equal(back.rotations, m.rotations)
    assert back.skeleton.names == m.skeleton.names
    assert not back.rotations.flags.writeable and not back.skeleton.offsets.flags.writeable
    assert np.array_equal(back.source.channel_values, m.source.channel_values)
    p = pickle.loads(pickle.dumps(m.posture(1)))
    assert np.allclose(p.joint_positions(), m.joint_positions()[1])


def _job(name: str) -> float:
    m = animkit.load(f"builtin:{name}")
    return float(m.joint_positions()[:, 0, 2].max())


def test_runs_in_worker_processes():
    names = ["walk", "run", "idle", "wave"]
    with mp.get_context("spawn").Pool(2) as pool:
        got = pool.map(_job, names)
    assert np.allclose(got, [_job(n) for n in names])
