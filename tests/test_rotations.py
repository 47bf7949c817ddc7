"""Rotations: conversions, round trips (property-based), robustness at singularities."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.spatial.transform import Rotation

from animkit import RotationError
from animkit import rotations as R

ORDERS = R.EULER_ORDERS
CONVENTIONS = ("intrinsic", "extrinsic")

finite = st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False)
quat_arrays = arrays(np.float64, st.tuples(st.integers(1, 6), st.just(4)), elements=finite).filter(
    lambda q: np.all(np.linalg.norm(q, axis=-1) > 1e-3)
)
angle = st.floats(-np.pi, np.pi, allow_nan=False)
euler_arrays = arrays(np.float64, st.tuples(st.integers(1, 6), st.just(3)), elements=angle)
vec3 = arrays(np.float64, st.just((3,)), elements=st.floats(-10, 10, allow_nan=False)).filter(
    lambda v: np.linalg.norm(v) > 1e-3
)


def same_rotation(a, b, atol=1e-9):
    """Quaternions equal up to sign."""
    a = R.quat_normalize(a)
    b = R.quat_normalize(b)
    return np.allclose(np.abs(np.sum(a * b, axis=-1)), 1.0, atol=atol)


@settings(max_examples=150, deadline=None)
@given(quat_arrays)
def test_matrix_round_trip(q):
    m = R.quat_to_matrix(q)
    assert np.allclose(m @ np.swapaxes(m, -1, -2), np.eye(3), atol=1e-9)
    assert np.allclose(np.linalg.det(m), 1.0)
    assert same_rotation(R.matrix_to_quat(m), q)


@settings(max_examples=60, deadline=None)
@given(euler_arrays, st.sampled_from(ORDERS), st.sampled_from(CONVENTIONS), st.booleans())
def test_euler_round_trip_all_orders(a, order, convention, degrees):
    if order[0] == order[2]:
        a = a.copy()
        a[:, 1] = np.abs(a[:, 1])  # proper Euler middle angle in [0, pi]
    else:
        a = a.copy()
        a[:, 1] *= 0.5  # Tait-Bryan middle angle in [-pi/2, pi/2]
    inp = np.rad2deg(a) if degrees else a
    q = R.euler_to_quat(inp, order, convention=convention, degrees=degrees)
    back = R.quat_to_euler(q, order, convention=convention, degrees=degrees)
    # same rotation always
    assert same_rotation(R.euler_to_quat(back, order, convention=convention, degrees=degrees), q)
    # and the same angles away from gimbal lock
    mid = a[:, 1] if order[0] == order[2] else a[:, 1] - np.pi / 2
    ok = np.abs(np.sin(mid)) > 1e-3 if order[0] == order[2] else np.abs(np.cos(a[:, 1])) > 1e-3
    period = 360.0 if degrees else 2 * np.pi
    diff = (back - inp + period / 2) % period - period / 2
    assert np.allclose(diff[ok], 0.0, atol=1e-6)
    # matrix path agrees
    m = R.euler_to_matrix(inp, order, convention=convention, degrees=degrees)
    assert np.allclose(m, R.quat_to_matrix(q), atol=1e-12)


@pytest.mark.parametrize("order", ORDERS)
@pytest.mark.parametrize("convention", CONVENTIONS)
def test_euler_matches_scipy(order, convention):
    rng = np.random.default_rng(1)
    a = rng.uniform(-np.pi, np.pi, (200, 3))
    seq = order if convention == "intrinsic" else order.lower()
    ref = Rotation.from_euler(seq, a)
    q = R.euler_to_quat(a, order, convention=convention)
    assert same_rotation(q, ref.as_quat(scalar_first=True))
    assert np.allclose(
        R.euler_to_matrix(a, order, convention=convention), ref.as_matrix(), atol=1e-12
    )
    ours = R.quat_to_euler(q, order, convention=convention)
    theirs = ref.as_euler(seq)
    assert np.allclose(ours, theirs, atol=1e-9)


@pytest.mark.parametrize("order", ORDERS)
@pytest.mark.parametrize("convention", CONVENTIONS)
def test_gimbal_lock(order, convention):
    rng = np.random.default_rng(2)
    a = rng.uniform(-np.pi, np.pi, (50, 3))
    proper = order[0] == order[2]
    for mid in (0.0, np.pi) if proper else (np.pi / 2, -np.pi / 2):
        a[:, 1] = mid
        q = R.euler_to_quat(a, order, convention=convention)
        back = R.quat_to_euler(q, order, convention=convention)
        assert np.all(np.isfinite(back))
        assert same_rotation(R.euler_to_quat(back, order, convention=convention), q)
        assert np.allclose(back[:, 2], 0.0)  # documented: third angle zero at gimbal lock
        # with `near` the original angles come back exactly
        near = R.quat_to_euler(q, order, convention=convention, near=a)
        assert np.allclose(near, a, atol=1e-9)


@settings(max_examples=60, deadline=None)
@given(euler_arrays, st.sampled_from(ORDERS))
def test_near_picks_equivalent_closest(a, order):
    q = R.euler_to_quat(a, order)
    shifted = a + 2 * np.pi * np.array([1.0, -1.0, 2.0])
    alt = R.euler_equivalent(shifted, order)
    assert same_rotation(R.euler_to_quat(alt, order), q)
    out = R.quat_to_euler(q, order, near=alt)
    assert same_rotation(R.euler_to_quat(out, order), q)
    assert np.sum((out - alt) ** 2) <= np.sum((R.quat_to_euler(q, order) - alt) ** 2) + 1e-9


@settings(max_examples=150, deadline=None)
@given(quat_arrays)
def test_rotvec_log_exp_round_trip(q):
    r = R.quat_to_rotvec(q)
    assert np.all(np.linalg.norm(r, axis=-1) <= np.pi + 1e-9)
    assert same_rotation(R.quat_from_rotvec(r), q)
    assert same_rotation(R.quat_exp(R.quat_log(q)), q)
    assert np.allclose(R.quat_log(q), 0.5 * r)
    axis, ang = R.quat_to_axis_angle(q)
    assert same_rotation(R.quat_from_axis_angle(axis, ang), q)
    ref = Rotation.from_quat(q, scalar_first=True).as_rotvec()
    # equal to scipy's, except at half turns where r and -r are the same rotation
    half_turn = np.isclose(np.linalg.norm(r, axis=-1), np.pi, atol=1e-6)
    assert np.all(np.isclose(ref, r, atol=1e-7).all(axis=-1) | half_turn)


def test_small_angles_are_stable():
    for theta in (0.0, 1e-300, 1e-12, 1e-8, 1e-5):
        r = np.array([theta, 0.0, 0.0])
        q = R.quat_from_rotvec(r)
        assert np.all(np.isfinite(q))
        assert np.allclose(R.quat_to_rotvec(q), r, atol=1e-15, rtol=1e-9)
    assert np.allclose(R.quat_to_rotvec([1.0, 0, 0, 0]), 0.0)
    axis, ang = R.quat_to_axis_angle([1.0, 0, 0, 0])
    assert ang == 0.0 and np.allclose(axis, [1, 0, 0])


@settings(max_examples=100, deadline=None)
@given(quat_arrays, quat_arrays, arrays(np.float64, st.just((3,)), elements=finite))
def test_product_inverse_apply(a, b, v):
    n = min(len(a), len(b))
    a, b = a[:n], b[:n]
    ab = R.quat_mul(a, b)
    # product applies b then a
    assert np.allclose(
        R.quat_apply(ab, v), R.quat_apply(a, R.quat_apply(b, v)), atol=1e-6 * (1 + np.abs(v).max())
    )
    assert np.allclose(R.quat_to_matrix(ab), R.quat_to_matrix(a) @ R.quat_to_matrix(b), atol=1e-9)
    ident = R.quat_mul(a, R.quat_inverse(a))
    assert np.allclose(ident, [1, 0, 0, 0], atol=1e-9)
    assert np.allclose(
        R.quat_apply(a, v),
        np.einsum("...ij,j->...i", R.quat_to_matrix(a), v),
        atol=1e-6 * (1 + np.abs(v).max()),
    )


def test_non_unit_input_is_normalised():
    q = np.array([2.0, 0.0, 0.0, 2.0])  # 90 deg about Z, norm 2.83
    assert np.allclose(R.quat_apply(q, [1.0, 0, 0]), [0, 1, 0])
    assert np.allclose(R.quat_to_matrix(q), R.quat_to_matrix(R.quat_normalize(q)))
    assert np.allclose(R.quat_to_euler(q, "XYZ", degrees=True), [0, 0, 90])


def test_zero_quaternion_raises():
    with pytest.raises(RotationError):
        R.quat_normalize([0.0, 0, 0, 0])
    with pytest.raises(RotationError):
        R.quat_to_matrix(np.zeros((2, 4)))
    with pytest.raises(RotationError):
        R.quat_normalize([np.nan, 0, 0, 1])
    with pytest.raises(RotationError):
        R.euler_to_quat([0, 0, 0], "XYQ")
    with pytest.raises(RotationError):
        R.euler_to_quat([0, 0, 0], "XYZ", convention="static")
    with pytest.raises(RotationError):
        R.quat_from_axis_angle([0, 0, 0], 1.0)


@settings(max_examples=100, deadline=None)
@given(quat_arrays, quat_arrays, st.floats(0, 1))
def test_slerp_shortest_arc(a, b, t):
    n = min(len(a), len(b))
    a, b = R.quat_normalize(a[:n]), R.quat_normalize(b[:n])
    s = R.quat_slerp(a, b, t)
    assert np.allclose(np.linalg.norm(s, axis=-1), 1.0)
    # constant angular speed on the shorter arc: angle(a, s) = t * angle(a, b)
    total = R.quat_angle(a, b)
    assert np.all(total <= np.pi + 1e-9)
    assert np.allclose(R.quat_angle(a, s), t * total, atol=1e-6)
    assert same_rotation(R.quat_slerp(a, b, 0.0), a)
    assert same_rotation(R.quat_slerp(a, b, 1.0), b)
    # antipodal representation of b gives the same path
    assert same_rotation(R.quat_slerp(a, -b, t), s)


def test_slerp_identical_and_antipodal():
    q = R.quat_normalize([0.3, 0.1, -0.2, 0.9])
    assert np.allclose(R.quat_slerp(q, q, 0.37), q)
    assert same_rotation(R.quat_slerp(q, -q, 0.37), q)  # same rotation: no motion
    z90 = R.quat_from_axis_angle([0, 0, 1], np.pi / 2)
    half = R.quat_slerp([1.0, 0, 0, 0], z90, 0.5)
    assert np.allclose(R.quat_angle(half), np.pi / 4)


def test_broadcasting_over_leading_dims():
    rng = np.random.default_rng(3)
    q = R.quat_normalize(rng.normal(size=(5, 7, 4)))
    v = rng.normal(size=(7, 3))
    out = R.quat_apply(q, v)
    assert out.shape == (5, 7, 3)
    e = R.quat_to_euler(q, "ZXY")
    assert e.shape == (5, 7, 3)
    assert R.quat_slerp(q, q[0], np.linspace(0, 1, 7)).shape == (5, 7, 4)
    assert R.quat_mul(q, q[:1]).shape == (5, 7, 4)
    assert R.matrix_to_quat(R.quat_to_matrix(q)).shape == (5, 7, 4)


def test_inputs_not_modified():
    q = np.array([[0.5, 0.5, 0.5, 0.5], [-1.0, 0, 0, 0]])
    before = q.copy()
    R.quat_canonical(q)
    R.quat_unroll(q)
    R.quat_to_euler(q, "XYZ")
    R.quat_average(q)
    assert np.array_equal(q, before)


def test_unroll_removes_sign_flips():
    rng = np.random.default_rng(4)
    q = R.quat_slerp([1.0, 0, 0, 0], R.quat_from_axis_angle([0, 1, 0], 3.0), np.linspace(0, 1, 50))
    flips = np.where(rng.random(50) < 0.5, -1.0, 1.0)[:, None]
    u = R.quat_unroll(q * flips)
    assert np.all(np.sum(u[1:] * u[:-1], axis=-1) > 0)
    assert same_rotation(u, q)


def test_average():
    z = [0.0, 0, 1]
    qs = R.quat_from_axis_angle(np.array([z, z, z]), np.array([0.1, 0.2, 0.3]))
    qs = qs * np.array([[1.0], [-1.0], [1.0]])  # signs must not matter
    avg = R.quat_average(qs)
    assert same_rotation(avg, R.quat_from_axis_angle(z, 0.2), atol=1e-6)
    w = R.quat_average(qs, weights=[1.0, 0.0, 0.0])
    assert same_rotation(w, qs[0])
    # batch of sets
    assert R.quat_average(np.stack([qs, qs])).shape == (2, 4)


def test_between():
    u = np.array([[1.0, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 0]])
    v = np.array([[0.0, 1, 0], [0, -1, 0], [0, 0, 1], [-1, -1, 0]])
    q = R.quat_between(u, v)
    un = u / np.linalg.norm(u, axis=-1, keepdims=True)
    vn = v / np.linalg.norm(v, axis=-1, keepdims=True)
    assert np.allclose(R.quat_apply(q, un), vn, atol=1e-9)


def test_orthonormalize():
    rng = np.random.default_rng(5)
    m = R.quat_to_matrix(R.quat_normalize(rng.normal(size=(10, 4))))
    noisy = m + 1e-3 * rng.normal(size=m.shape)
    o = R.matrix_orthonormalize(noisy)
    assert np.allclose(o @ np.swapaxes(o, -1, -2), np.eye(3), atol=1e-12)
    assert np.allclose(o, m, atol=5e-3)


def test_slerp_literal_of_antipodal_pair_is_finite_and_on_a_great_circle():
    # regression: quat_slerp(q, -q, t, shortest=False) returned NaN at t = 0.5
    rng = np.random.default_rng(11)
    q = R.quat_normalize(rng.normal(size=(20, 4)))
    for t in (0.0, 0.25, 0.5, 0.75, 1.0):
        out = R.quat_slerp(q, -q, t, shortest=False)
        assert np.all(np.isfinite(out))
        assert np.allclose(np.linalg.norm(out, axis=-1), 1.0)
        # the literal path from q to -q turns the quaternion by t * pi in 4-D
        assert np.allclose(np.abs(np.sum(out * q, axis=-1)), abs(np.cos(t * np.pi)), atol=1e-9)
    assert np.allclose(R.quat_slerp(q, -q, 1.0, shortest=False), -q, atol=1e-9)
    # and as a rotation it is a rotation by 2 * t * pi (scipy as the oracle of the angle)
    out = R.quat_slerp(q, -q, 0.25, shortest=False)
    rel = Rotation.from_quat(q[:, [1, 2, 3, 0]]).inv() * Rotation.from_quat(out[:, [1, 2, 3, 0]])
    assert np.allclose(rel.magnitude(), np.pi / 2, atol=1e-9)


def test_average_weights_follow_the_callers_layout_for_any_axis():
    # regression: with axis != -2 the weights had to be given in the moved layout
    rng = np.random.default_rng(12)
    rv = rng.normal(scale=0.4, size=(3, 5, 3))  # 3 sets along axis 0, 5 batches
    q = R.quat_from_rotvec(rv)  # (3, 5, 4): the set axis is 0
    w = rng.random((3, 5)) + 0.1
    got = R.quat_average(q, weights=w, axis=0)
    assert got.shape == (5, 4)
    for b in range(5):  # scipy's weighted mean (the same Markley eigenvector definition)
        ref = Rotation.from_quat(q[:, b][:, [1, 2, 3, 0]]).mean(weights=w[:, b]).as_quat()
        assert same_rotation(got[b], ref[[3, 0, 1, 2]], atol=1e-9)
    with pytest.raises(R.RotationError):
        R.quat_average(q, weights=np.zeros((3, 5)), axis=0)
    with pytest.raises(R.RotationError):
        R.quat_average(q, axis=-1)
