"""imulib.quaternion against closed forms and scipy's Rotation (an independent implementation)."""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from imulib import quaternion

EPS = np.finfo(float).eps
RNG = np.random.default_rng(26)
ROTVECS = RNG.normal(scale=1.0, size=(500, 3))  # angles up to ~4 rad: every branch of Log


def _scipy(q):
    return Rotation.from_quat(np.asarray(q)[..., [1, 2, 3, 0]])  # scipy is scalar last


@pytest.mark.parametrize("theta", [0.0, 1e-9, 0.3, math.pi / 2, 3.0])
def test_exp_about_z_is_the_closed_form(theta):
    # Sola 2017, eq. 101: Exp(θ e_z) = [cos(θ/2), 0, 0, sin(θ/2)]; R = Rz(θ)
    q = quaternion.exp([0.0, 0.0, theta])
    np.testing.assert_allclose(q, [math.cos(theta / 2), 0, 0, math.sin(theta / 2)], atol=1e-17)
    c, s = math.cos(theta), math.sin(theta)
    Rz = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
    np.testing.assert_allclose(quaternion.matrix(q), Rz, rtol=0, atol=2 * EPS)


def test_product_of_the_units_is_hamiltons():
    one, i, j, k = np.eye(4)
    for a, b, c in [(i, j, k), (j, k, i), (k, i, j)]:
        np.testing.assert_array_equal(quaternion.multiply(a, b), c)
        np.testing.assert_array_equal(quaternion.multiply(b, a), -c)
    for u in (i, j, k):
        np.testing.assert_array_equal(quaternion.multiply(u, u), -one)


def test_product_is_associative_and_the_conjugate_inverts():
    p, q, r = (quaternion.exp(RNG.normal(size=(200, 3))) for _ in range(3))
    left = quaternion.multiply(quaternion.multiply(p, q), r)
    right = quaternion.multiply(p, quaternion.multiply(q, r))
    np.testing.assert_allclose(left, right, rtol=0, atol=8 * EPS)
    identity = quaternion.multiply(p, quaternion.conjugate(p))
    np.testing.assert_allclose(identity, np.broadcast_to([1.0, 0, 0, 0], p.shape), atol=4 * EPS)


def test_matrix_is_a_rotation_and_a_homomorphism():
    p, q = quaternion.exp(ROTVECS), quaternion.exp(ROTVECS[::-1])
    R = quaternion.matrix(p)
    np.testing.assert_allclose(
        R @ np.swapaxes(R, 1, 2), np.broadcast_to(np.eye(3), R.shape), rtol=0, atol=8 * EPS
    )
    np.testing.assert_allclose(np.linalg.det(R), 1.0, rtol=0, atol=8 * EPS)
    # R(p ⊗ q) = R(p) R(q)
    np.testing.assert_allclose(
        quaternion.matrix(quaternion.multiply(p, q)),
        R @ quaternion.matrix(q),
        rtol=0,
        atol=16 * EPS,
    )


def test_agrees_with_scipy_rotation():
    q = quaternion.exp(ROTVECS)
    np.testing.assert_allclose(
        q[:, [1, 2, 3, 0]] * np.sign(q[:, :1]),
        Rotation.from_rotvec(ROTVECS).as_quat(canonical=True),
        atol=1e-12,
    )
    np.testing.assert_allclose(quaternion.matrix(q), _scipy(q).as_matrix(), rtol=0, atol=1e-12)
    p = q[::-1]
    product = quaternion.multiply(p, q)
    np.testing.assert_allclose(
        quaternion.matrix(product), (_scipy(p) * _scipy(q)).as_matrix(), rtol=0, atol=1e-12
    )
    np.testing.assert_allclose(quaternion.log(q), _scipy(q).as_rotvec(), rtol=0, atol=1e-12)


def test_log_inverts_exp_the_shorter_way_round():
    small = ROTVECS[np.linalg.norm(ROTVECS, axis=1) < math.pi]
    np.testing.assert_allclose(quaternion.log(quaternion.exp(small)), small, atol=1e-12)
    np.testing.assert_allclose(quaternion.log(-quaternion.exp(small)), small, atol=1e-12)
    assert quaternion.log([1.0, 0, 0, 0]).tolist() == [0.0, 0.0, 0.0]


def test_single_paths_are_the_array_formulas():
    # The per-sample functions share the array functions' component formulas: the product
    # and the matrix are the same IEEE arithmetic (bit for bit), the exponential differs only
    # by the libm's sine and cosine (math against numpy).
    q = quaternion.exp(ROTVECS)
    for k in range(0, 500, 7):
        assert np.array_equal(
            quaternion.multiply_single(q[k], q[k - 1]), quaternion.multiply(q[k], q[k - 1])
        )
        assert np.array_equal(quaternion.matrix_single(q[k]), quaternion.matrix(q[k]))
        np.testing.assert_allclose(quaternion.exp_single(ROTVECS[k]), q[k], rtol=0, atol=4 * EPS)
    # below the small-angle switch both use the limit sin(θ/2)/θ = 1/2
    tiny = np.array([3e-9, -2e-9, 1e-9])
    np.testing.assert_array_equal(quaternion.exp_single(tiny), quaternion.exp(tiny))


def test_broadcasts_over_leading_axes_and_normalizes():
    q = quaternion.exp(ROTVECS.reshape(50, 10, 3))
    assert q.shape == (50, 10, 4) and quaternion.matrix(q).shape == (50, 10, 3, 3)
    assert quaternion.multiply(q, q[0, 0]).shape == (50, 10, 4)
    np.testing.assert_allclose(
        np.linalg.norm(quaternion.normalize(3.0 * q), axis=-1), 1.0, atol=2 * EPS
    )


def test_slerp_agrees_with_scipy_and_turns_the_shorter_way():
    # SciPy's Slerp (an independent implementation) on random knots, irregular times, queries
    # on and between the knots; q and −q are one rotation, so compare rotation matrices.
    from scipy.spatial.transform import Slerp

    t_knots = np.cumsum(RNG.uniform(0.001, 0.02, 200))
    q_knots = quaternion.exp(np.cumsum(RNG.normal(scale=0.3, size=(200, 3)), axis=0))
    q_knots[::7] *= -1  # sign flips between knots: the shorter way round must be taken
    t_query = np.concatenate([t_knots, RNG.uniform(t_knots[0], t_knots[-1], 1000)])
    ours = quaternion.slerp(t_knots, q_knots, t_query)
    theirs = Slerp(t_knots, _scipy(q_knots))(t_query)
    np.testing.assert_allclose(quaternion.matrix(ours), theirs.as_matrix(), rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(ours, axis=1), 1.0, rtol=0, atol=4 * EPS)


def test_slerp_refuses_times_outside_its_knots():
    q = quaternion.exp(np.zeros((2, 3)))
    with pytest.raises(ValueError, match="leave the knots"):
        quaternion.slerp([0.0, 1.0], q, [1.5])
    with pytest.raises(ValueError, match="increasing"):
        quaternion.slerp([0.0, 0.0], q, [0.0])
