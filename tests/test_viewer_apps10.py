"""The motion transition, motion deformation and retargeting apps' logic, server side (no
browser): viewers without their loop thread, driven by ``tick``, ``press`` and ``click`` as the
viewer's loop does. Oracles: the clips' own intervals (the sequence of clips played, where the
blends lie), forward kinematics of the source motions and key postures, the course's figures
(key 0.80 s, blend-in 0.70 s, blend-out 0.50 s, the hand 0.2 m down), scipy rotations, and a BVH
written by the app read back with the loader."""

from __future__ import annotations

import re
import socket

import numpy as np
import pytest

from animkit.viewer import start
from animkit.viewer.framework import Track, timeline_svg

FT = 1 / 30
LOCOMOTION = "bvh/bandai_namco/locomotion"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def make_viewer():
    made = []

    def make(files=(), **kw):
        v = start([str(f) for f in files], port=free_port(), test_mode=True, threaded=False, **kw)
        made.append(v)
        return v

    yield make
    for v in made:
        assert v.errors == [], "".join(v.errors)  # an exception in an app fails the test
        v.stop()


def run(v, seconds: float, every=None) -> list:
    """Tick the viewer for ``seconds`` (frames of 1/30 s); ``every(app)`` is recorded per
    frame."""
    out = []
    for _ in range(round(seconds / FT)):
        v.tick(FT, readout=False)
        if every is not None:
            out.append(every(v.app))
    return out


# ---------------------------------------------------------------------- the timeline strip


def test_timeline_window_scrolls_and_draws_now():
    """With a window the axis spans it: a row placed at its offset is drawn where the window
    puts it, parts outside are clipped, and the current-time line crosses every row."""
    rows = [
        Track("previous", 2.0, None, spans=((0.0, 0.5), (1.5, 2.0)), offset=1.0),
        Track("next", 2.0, 0.25, spans=((0.0, 0.5),), keys=(1.0,), offset=2.5),
    ]
    width, label_w = 280, 70
    w = width - label_w - 4
    svg = timeline_svg(rows, width=width, window=(0.75, 5.75), now=2.75)

    def x(t):  # independent: the window maps linearly onto the bar area
        return label_w + w * (min(max(t, 0.75), 5.75) - 0.75) / 5.0

    now = re.search(r"class='now all' x1='([\d.]+)'", svg)
    assert now and abs(float(now.group(1)) - x(2.75)) < 0.06
    rects = [
        (float(a), float(b))
        for a, b in re.findall(
            r"<rect (?:class='span' )?x='([\d.]+)' y='\d+' width='([\d.]+)'", svg
        )
    ]
    # previous: bar 1.0..3.0, bands 1.0..1.5 and 2.5..3.0; next: bar 2.5..4.5, band 2.5..3.0
    want = [(1.0, 3.0), (1.0, 1.5), (2.5, 3.0), (2.5, 4.5), (2.5, 3.0)]
    assert len(rects) == len(want)
    for (xa, wd), (a, b) in zip(rects, want, strict=True):
        assert abs(xa - x(a)) < 0.06 and abs(wd - (x(b) - x(a))) < 0.1
    key = re.search(r"class='key' x1='([\d.]+)'", svg)
    assert abs(float(key.group(1)) - x(3.5)) < 0.06
    # a band wholly before the window is left out; the axis is labelled with the window
    svg2 = timeline_svg(rows, width=width, window=(3.6, 8.6), now=4.0)
    assert svg2.count("class='span'") == 0 and "3.6 s" in svg2 and "8.60 s" in svg2
    # without a window: as before (0 .. the longest track), no line across the rows
    plain = timeline_svg([Track("a", 2.0, 0.5)], width=width)
    assert "class='now all'" not in plain and ">0<" in plain and "2.00 s" in plain


def test_special_hotkeys_reach_the_app(make_viewer):
    """viser spells special keys in lower case ("space", "arrowup"): the viewer passes the
    app's own spelling whatever the case it is pressed in."""
    v = make_viewer()
    v.switch_app("Motion transition")
    app = v.app
    before = list(app.seq.queued)
    v.press("ArrowUp")
    v.press("arrowup")
    assert app.seq.queued == [*before, 1, 2]


# ---------------------------------------------------------------------- motion transition


def test_transition_plays_the_queue_in_order_blending_over_the_intervals(make_viewer):
    v = make_viewer()
    v.switch_app("Motion transition")
    app = v.app
    assert app.names == ["walk", "run", "slow walk"] and app.mode == "transition"
    run(v, 0.2)
    v.press("2")
    v.press("3")
    assert app.seq.queued == [1, 2]

    def rec(a):
        items = {round(x[1], 6): x for x in a.timeline_items()}
        return a.time(), a.seq.state, a.seq.weight, a.indices(), a.colour(), items

    frames = run(v, 7.0, rec)
    played = [frames[0][3][1]]
    for f in frames:
        if f[3][1] != played[-1]:
            played.append(f[3][1])
    assert played[:3] == [0, 1, 2]  # walk, then run, then the slow walk
    assert played[3:] in ([], [2], [2, 2]) and all(p == 2 for p in played[2:])  # it repeats
    # every blended frame lies in the overlap of the previous clip's blend-out interval and
    # the next clip's blend-in interval (the clips' own fields, in stream time)
    blended = [f for f in frames if f[1] == "transition"]
    assert len(blended) > 10
    clips = app.clips
    for t, _, w, (prev, cur, _), rgb, items in blended:
        starts = sorted(items)
        mine = max(s for s in starts if s <= t + 1e-9)  # the incoming clip's start
        before = max(s for s in starts if s < mine)
        i_cur, a_cur = items[mine][0], items[mine][1]
        i_prev, a_prev = items[before][0], items[before][1]
        assert (i_prev, i_cur) == (prev, cur)
        cb, cp = clips[cur], clips[prev]
        assert a_cur - 1e-9 <= t <= a_cur + (cb.blend_in - cb.begin) + FT
        assert a_prev + (cp.blend_out - cp.begin) - 1e-9 <= t <= a_prev + cp.duration + FT
        assert 0.0 <= w <= 1.0
        # the colour blends between the two clips' colours by the weight
        want = np.rint((1 - w) * np.array(app.colours[prev]) + w * np.array(app.colours[cur]))
        assert np.abs(np.array(rgb) - want).max() <= 1
    # the drawn character never jumps: no joint moves further in a frame than twice the
    # largest frame-to-frame move of the clips themselves (FK of their own frames)
    v2 = make_viewer()
    v2.switch_app("Motion transition")
    app2 = v2.app
    v2.press("2")
    v2.press("3")
    drawn = np.array(run(v2, 7.0, lambda a: a.view.positions.copy()))
    step = np.linalg.norm(np.diff(drawn, axis=0), axis=-1).max()
    own = (
        max(
            np.linalg.norm(np.diff(c.motion.joint_positions(), axis=0), axis=-1).max()
            for c in app2.clips
        )
        * app2.base.display_scale
    )
    assert step <= 2.0 * own, (step, own)


def test_transition_d_cycles_modes_and_connection_starts_at_the_end(make_viewer):
    v = make_viewer()
    v.switch_app("Motion transition")
    app = v.app
    seen = [app.mode]
    for _ in range(3):
        v.press("D")
        seen.append(app.mode)
    assert seen == ["transition", "connection", "inertialization", "transition"]
    v.press("D")  # connection: the next clip starts at the previous one's end, no blend
    v.press("2")
    states = run(v, 5.0, lambda a: (a.seq.state, a.timeline_items()))
    assert all(s != "transition" for s, _ in states)
    _, items = states[-1]
    walk = app.clips[0]
    first_run = next(x for x in items if x[0] == 1)
    assert abs(first_run[1] - walk.duration) < 1e-9  # run begins where the walk ended
    v.press("D")  # inertialization: switch at the blend-out start, the offset decays
    v.press("3")
    states = run(v, 6.0, lambda a: (a.seq.state, a.indices()))
    assert any(s == "transition" for s, _ in states)
    assert states[-1][1][1] == 2


def test_transition_click_and_up_queue_the_next_in_cycle(make_viewer):
    v = make_viewer()
    v.switch_app("Motion transition")
    app = v.app
    v.click((0.0, 1.0, 5.0), (0.0, 0.0, -1.0))  # anywhere in the scene
    assert app.seq.queued == [1]
    v.press("arrowup")
    v.press("arrowup")
    assert app.seq.queued == [1, 2, 0]
    assert "Queued: run → slow walk → walk" in app.info.content


def test_transition_timeline_rows_and_window(make_viewer):
    v = make_viewer()
    v.switch_app("Motion transition")
    app = v.app
    v.press("2")
    run(v, 2.0)
    t = app.time()
    t0, t1, now = app.timeline_window()
    assert (t0, t1, now) == pytest.approx((t - 2.0, t + 3.0, t))
    rows = app.tracks()
    assert [r.name for r in rows[:3]] == ["previous", "transition", "next"]
    items = app.timeline_items()
    for r in (rows[0], rows[2]):  # each clip's blend intervals as bands, at its start
        i = next(x[0] for x in items if abs(x[1] - r.offset) < 1e-9)
        c = app.clips[i]
        assert r.duration == pytest.approx(c.duration)
        assert r.spans[0] == pytest.approx((0.0, c.blend_in - c.begin))
        assert r.spans[1] == pytest.approx((c.blend_out - c.begin, c.duration))
    v.refresh_readout()
    svg = v.strip.content
    assert "class='now all'" in svg and f"{t1:.2f} s" in svg


def test_transition_seek_back_restarts_the_stream(make_viewer):
    v = make_viewer()
    v.switch_app("Motion transition")
    app = v.app
    run(v, 3.0)
    at3 = app.view.positions.copy()
    v.seek(1.0)
    assert app.time() == pytest.approx(1.0)
    v.seek(3.0)
    assert app.time() == pytest.approx(3.0)
    np.testing.assert_allclose(app.view.positions, at3, atol=1e-6)


def test_transition_uses_three_walks_of_the_folder(make_viewer, shared_data):
    v = make_viewer(folder=shared_data / LOCOMOTION)
    v.switch_app("Motion transition")
    app = v.app
    assert len(app.clips) == 3 and all("walk" in e.name for e in app._folder_cache.values())
    skeleton = app.clips[0].motion.skeleton
    assert all(c.motion.skeleton.is_equivalent(skeleton) for c in app.clips)
    assert app.base.display_scale < 0.05  # the Bandai files are in cm
    v.press("2")
    played = {ix[1] for ix in run(v, 4.0, lambda a: a.indices())}
    assert played == {0, 1}
