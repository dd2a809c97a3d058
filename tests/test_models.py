"""Tests of imulib.models: the thesis's state-space models and their observability.

Expected values come from three independent places: the closed forms the thesis prints
(eqs. 4.18-4.21 and 4.29-4.31), filterpy 1.4.5's ``Q_continuous_white_noise`` and
``Q_discrete_white_noise`` (Bar-Shalom et al. 2001, §6.2-6.3), and the Van Loan (1978) matrix
exponential, which computes ∫₀^Δt e^{As} L q Lᵀ e^{Aᵀs} ds without any closed form. Matrices
built from the same formulas agree to rounding, so the tolerance is rtol = 1e-12.
"""

import dataclasses
import doctest

import numpy as np
import pytest
import scipy.linalg
from filterpy.common import Q_continuous_white_noise, Q_discrete_white_noise

import imulib.models
from imulib.models import constant_acceleration, constant_velocity, observability

RTOL = 1e-12
DTS = [0.02, 0.1, 1.0]  # 50 Hz (the LSM303 library's default ODR), 10 Hz (its Serial example), 1 s


def thesis_q_cv(dt):
    """Thesis eq. 4.21, per axis, per unit q."""
    return np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]])


def thesis_q_ca(dt):
    """Thesis eq. 4.31, per axis, per unit q."""
    return np.array(
        [
            [dt**5 / 20, dt**4 / 8, dt**3 / 6],
            [dt**4 / 8, dt**3 / 3, dt**2 / 2],
            [dt**3 / 6, dt**2 / 2, dt],
        ]
    )


def van_loan(A, L, q, dt):
    """Discretise x' = A x + L w, E[w wᵀ] = q δ(t) (Van Loan 1978): returns F and Q."""
    n = A.shape[0]
    M = np.zeros((2 * n, 2 * n))
    M[:n, :n] = -A
    M[:n, n:] = L @ L.T * q
    M[n:, n:] = A.T
    E = scipy.linalg.expm(M * dt)
    F = E[n:, n:].T
    return F, F @ E[:n, n:]


# --------------------------------------------------------------------------------------------
# Q matrices
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("axes", [1, 2, 3])
@pytest.mark.parametrize("dt", DTS)
def test_continuous_q_is_thesis_eq_4_21_and_filterpy(dt, axes):
    q = 0.37
    model = constant_velocity(dt, q, 1e-4, axes=axes)
    np.testing.assert_allclose(
        model.Q, scipy.linalg.block_diag(*[q * thesis_q_cv(dt)] * axes), rtol=RTOL, atol=0
    )
    # filterpy orders axis by axis ([x, vx, y, vy]) with order_by_dim=True, like the thesis.
    expected = Q_continuous_white_noise(2, dt=dt, spectral_density=q, block_size=axes)
    np.testing.assert_allclose(model.Q, expected, rtol=RTOL, atol=0)


@pytest.mark.parametrize("axes", [1, 2, 3])
@pytest.mark.parametrize("dt", DTS)
def test_continuous_q_is_thesis_eq_4_31_and_filterpy(dt, axes):
    q = 2.5
    model = constant_acceleration(dt, q, 1e-4, axes=axes)
    np.testing.assert_allclose(
        model.Q, scipy.linalg.block_diag(*[q * thesis_q_ca(dt)] * axes), rtol=RTOL, atol=0
    )
    expected = Q_continuous_white_noise(3, dt=dt, spectral_density=q, block_size=axes)
    np.testing.assert_allclose(model.Q, expected, rtol=RTOL, atol=0)


@pytest.mark.parametrize("axes", [1, 2, 3])
@pytest.mark.parametrize("dt", DTS)
def test_discrete_q_is_gamma_gamma_t_and_filterpy(dt, axes):
    var = 0.8
    cv = constant_velocity(dt, var, 1e-4, axes=axes, q_form="discrete")
    ca = constant_acceleration(dt, var, 1e-4, axes=axes, q_form="discrete")
    np.testing.assert_allclose(
        cv.Q, Q_discrete_white_noise(2, dt=dt, var=var, block_size=axes), rtol=RTOL, atol=0
    )
    np.testing.assert_allclose(
        ca.Q, Q_discrete_white_noise(3, dt=dt, var=var, block_size=axes), rtol=RTOL, atol=0
    )
    # Bar-Shalom's DWNA / DWPA: Q = Γ Γᵀ σ² with the thesis's own G (eqs. 4.19, 4.29).
    np.testing.assert_allclose(cv.Q, cv.G @ cv.G.T * var, rtol=RTOL, atol=0)
    np.testing.assert_allclose(ca.Q, ca.G @ ca.G.T * var, rtol=RTOL, atol=0)


def test_filterpy_interleaved_ordering_is_not_ours():
    # order_by_dim=False orders [x, y, vx, vy]: a different matrix for two axes.
    model = constant_velocity(0.1, 1.0, 1e-4, axes=2)
    interleaved = Q_continuous_white_noise(
        2, dt=0.1, spectral_density=1.0, block_size=2, order_by_dim=False
    )
    assert not np.allclose(model.Q, interleaved)
    # It is the same matrix with the state permuted to [x, vx, y, vy].
    perm = [0, 2, 1, 3]
    np.testing.assert_allclose(model.Q, interleaved[np.ix_(perm, perm)], rtol=RTOL)


@pytest.mark.parametrize("dt", DTS)
def test_continuous_q_equals_van_loan_integral(dt):
    # Constant velocity: white acceleration drives velocity; constant acceleration: white jerk.
    A2 = np.array([[0.0, 1.0], [0.0, 0.0]])
    L2 = np.array([[0.0], [1.0]])
    F, Q = van_loan(A2, L2, 0.7, dt)
    model = constant_velocity(dt, 0.7, 1e-4, axes=1)
    np.testing.assert_allclose(model.F, F, rtol=RTOL, atol=1e-15)
    np.testing.assert_allclose(model.Q, Q, rtol=1e-10, atol=0)

    A3 = np.diag([1.0, 1.0], k=1)
    L3 = np.array([[0.0], [0.0], [1.0]])
    F, Q = van_loan(A3, L3, 0.7, dt)
    model = constant_acceleration(dt, 0.7, 1e-4, axes=1)
    np.testing.assert_allclose(model.F, F, rtol=RTOL, atol=1e-15)
    np.testing.assert_allclose(model.Q, Q, rtol=1e-10, atol=0)


def test_continuous_and_discrete_forms_differ():
    # The finding the thesis teaches: the same q gives different Q in the two forms.
    dt = 0.02
    cont = constant_velocity(dt, 1.0, 1e-4, axes=1).Q
    disc = constant_velocity(dt, 1.0, 1e-4, axes=1, q_form="discrete").Q
    # Velocity variance per step: q Δt (continuous) against σ² Δt² (discrete).
    assert cont[1, 1] == pytest.approx(dt, rel=RTOL)
    assert disc[1, 1] == pytest.approx(dt**2, rel=RTOL)
    # The continuous Q is positive definite, the discrete one has rank 1 per axis.
    assert np.linalg.matrix_rank(cont) == 2
    assert np.linalg.matrix_rank(disc) == 1


def test_q_per_axis():
    model = constant_velocity(0.1, [1.0, 4.0], 1e-4, axes=2)
    np.testing.assert_allclose(model.Q[2:, 2:], 4.0 * model.Q[:2, :2], rtol=RTOL)
    np.testing.assert_array_equal(model.q, [1.0, 4.0])


# --------------------------------------------------------------------------------------------
# F, G, H and names
# --------------------------------------------------------------------------------------------


def test_thesis_model_1_matrices():
    dt = 0.1
    m = constant_velocity(dt, 1.0, 1e-4)  # thesis defaults: two axes, velocity measured
    # Thesis eq. 4.18 (F), 4.19 (G), 4.20 (H).
    F = np.array([[1, dt, 0, 0], [0, 1, 0, 0], [0, 0, 1, dt], [0, 0, 0, 1]])
    G = np.array([[dt**2 / 2, 0], [dt, 0], [0, dt**2 / 2], [0, dt]])
    H = np.array([[0, 1, 0, 0], [0, 0, 0, 1]])
    np.testing.assert_allclose(m.F, F, rtol=RTOL)
    np.testing.assert_allclose(m.G, G, rtol=RTOL)
    np.testing.assert_array_equal(m.H, H)
    assert m.state_names == ("x", "vx", "y", "vy")
    assert m.measurement_names == ("vx", "vy")
    assert (m.n, m.m, m.axes, m.order) == (4, 2, 2, 2)
    assert m.measure == "velocity" and m.q_form == "continuous" and m.dt == dt
    assert m.kind == "constant_velocity"


def test_thesis_model_2_matrices():
    dt = 0.1
    m = constant_acceleration(dt, 1.0, 1e-4)  # two axes, acceleration measured
    blk = np.array([[1, dt, dt**2 / 2], [0, 1, dt], [0, 0, 1]])  # thesis eq. 4.29
    np.testing.assert_allclose(m.F, scipy.linalg.block_diag(blk, blk), rtol=RTOL)
    g = np.array([[dt**2 / 2], [dt], [1.0]])
    np.testing.assert_allclose(m.G, scipy.linalg.block_diag(g, g), rtol=RTOL)
    H = np.zeros((2, 6))
    H[0, 2] = H[1, 5] = 1.0  # thesis eq. 4.30
    np.testing.assert_array_equal(m.H, H)
    assert m.state_names == ("x", "vx", "ax", "y", "vy", "ay")
    assert m.measurement_names == ("ax", "ay")


@pytest.mark.parametrize("axes", [1, 2, 3])
def test_shapes_and_block_structure(axes):
    for build, order in ((constant_velocity, 2), (constant_acceleration, 3)):
        m = build(0.05, 1.0, 1e-3, axes=axes, measure="velocity")
        n = order * axes
        assert m.F.shape == (n, n) and m.Q.shape == (n, n) and m.G.shape == (n, axes)
        assert m.H.shape == (axes, n) and m.R.shape == (axes, axes)
        # No coupling between axes: everything outside the diagonal blocks is zero.
        mask = scipy.linalg.block_diag(*[np.ones((order, order))] * axes) == 0
        assert not m.F[mask].any() and not m.Q[mask].any()
        # F is the exact discretisation e^{AΔt} of the integrator chain.
        A = np.diag(np.ones(order - 1), k=1)
        np.testing.assert_allclose(m.F[:order, :order], scipy.linalg.expm(A * 0.05), rtol=RTOL)
        assert m.state_names[-order:][0] == "xyz"[axes - 1]


def test_measure_tuple():
    m = constant_velocity(0.1, 1.0, [1e-2, 1e-4, 2e-2, 2e-4], measure=("position", "velocity"))
    assert m.measure == ("position", "velocity")
    assert m.measurement_names == ("x", "vx", "y", "vy")
    np.testing.assert_array_equal(m.H, np.eye(4))
    np.testing.assert_array_equal(np.diag(m.R), [1e-2, 1e-4, 2e-2, 2e-4])
    m = constant_acceleration(0.1, 1.0, 1e-3, axes=1, measure=("acceleration", "position"))
    assert m.measurement_names == ("ax", "x")


def test_r_forms():
    full = np.array([[2.0, 0.5], [0.5, 1.0]])
    np.testing.assert_array_equal(constant_velocity(0.1, 1, 0.3).R, 0.3 * np.eye(2))
    np.testing.assert_array_equal(constant_velocity(0.1, 1, [0.3, 0.4]).R, np.diag([0.3, 0.4]))
    np.testing.assert_array_equal(constant_velocity(0.1, 1, full).R, full)


def test_model_is_frozen_and_read_only():
    m = constant_velocity(0.1, 1.0, 1e-4)
    with pytest.raises(dataclasses.FrozenInstanceError):
        m.dt = 0.2
    for name in ("F", "G", "H", "Q", "R"):
        with pytest.raises(ValueError, match="read-only"):
            getattr(m, name)[0, 0] = 5.0


# --------------------------------------------------------------------------------------------
# Observability
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("axes", [1, 2, 3])
@pytest.mark.parametrize(
    ("build", "measure", "unobservable_per_axis"),
    [
        # Measuring derivative d of an integrator chain leaves the d lower derivatives
        # unobservable: a constant offset in them never shows in z (Kalman 1963).
        (constant_velocity, "position", ()),
        (constant_velocity, "velocity", ("",)),
        (constant_velocity, ("position", "velocity"), ()),
        (constant_acceleration, "position", ()),
        (constant_acceleration, "velocity", ("",)),
        (constant_acceleration, "acceleration", ("", "v")),
    ],
)
def test_observability_rank_and_names(build, measure, unobservable_per_axis, axes):
    # dt = 1e-4 s makes the observability matrix's columns differ by ~1e8: the rank must not
    # depend on that scaling.
    for dt in (1e-4, 0.02, 1.0):
        model = build(dt, 1.0, 1e-4, axes=axes, measure=measure)
        obs = observability(model)
        expected_names = tuple(p + a for a in "xyz"[:axes] for p in unobservable_per_axis)
        assert obs.n == model.n
        assert obs.rank == model.n - len(expected_names)
        assert obs.unobservable_states == expected_names
        assert obs.axis_aligned
        assert obs.observable == (not expected_names)
        # The unobservable basis spans the null space of the observability matrix, and it is
        # orthogonal to the observable basis.
        np.testing.assert_allclose(obs.matrix @ obs.unobservable_basis, 0.0, atol=1e-12)
        basis = np.hstack([obs.observable_basis, obs.unobservable_basis])
        np.testing.assert_allclose(basis.T @ basis, np.eye(model.n), atol=1e-12)


def test_thesis_models_observability_ranks():
    # Closed form: with only the highest derivative measured (thesis §4.1.2, eqs. 4.20 and
    # 4.30), [H; HF; HF²] has rank 1 per axis: 1 of 2 (model 1), 1 of 3 (model 2).
    obs1 = observability(constant_velocity(0.02, 1.0, 1e-4))
    obs2 = observability(constant_acceleration(0.02, 1.0, 1e-4))
    assert (obs1.rank, obs1.n, obs1.unobservable_states) == (2, 4, ("x", "y"))
    assert (obs2.rank, obs2.n, obs2.unobservable_states) == (2, 6, ("x", "vx", "y", "vy"))
    # Cross-check the rank with numpy's own threshold at Δt = 1 s, where the scaling is benign.
    for model in (constant_velocity(1.0, 1.0, 1.0), constant_acceleration(1.0, 1.0, 1.0)):
        assert observability(model).rank == np.linalg.matrix_rank(observability(model).matrix)


# --------------------------------------------------------------------------------------------
# Bad input
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("build", [constant_velocity, constant_acceleration])
@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"dt": 0.0}, "dt must be a finite positive"),
        ({"dt": -0.1}, "dt must be a finite positive"),
        ({"dt": np.nan}, "dt must be a finite positive"),
        ({"dt": np.inf}, "dt must be a finite positive"),
        ({"q": -1.0}, "q is a noise intensity"),
        ({"q": np.nan}, "q must be finite"),
        ({"q": [1.0, 2.0, 3.0]}, "one value per axis"),
        ({"r": 0.0}, "positive definite"),
        ({"r": -1e-4}, "positive definite"),
        ({"r": [1e-4, 0.0]}, "positive definite"),
        ({"r": [[1.0, 0.5], [0.4, 1.0]]}, "symmetric"),
        ({"r": [[1.0, 2.0], [2.0, 1.0]]}, "positive definite"),
        ({"r": np.ones(3)}, "r must be a scalar variance"),
        ({"r": np.nan}, "must be finite"),
        ({"axes": 0}, "axes must be 1, 2 or 3"),
        ({"axes": 4}, "axes must be 1, 2 or 3"),
        ({"measure": "jerk"}, "measure must be one of"),
        ({"measure": ()}, "at least one"),
        ({"measure": ("velocity", "velocity")}, "twice"),
        ({"q_form": "exact"}, "q_form must be one of"),
    ],
)
def test_bad_input_raises_value_error(build, kwargs, match):
    args = {"dt": 0.1, "q": 1.0, "r": 1e-4, "axes": 2, **kwargs}
    with pytest.raises(ValueError, match=match):
        build(args.pop("dt"), args.pop("q"), args.pop("r"), **args)


@pytest.mark.parametrize("bad", [2.0, True, "2"])
def test_axes_must_be_an_integer(bad):
    with pytest.raises(TypeError, match="axes must be an integer"):
        constant_velocity(0.1, 1.0, 1e-4, axes=bad)


def test_dt_must_be_a_number():
    with pytest.raises(TypeError, match="dt must be a real number"):
        constant_velocity("fast", 1.0, 1e-4)


def test_constant_velocity_rejects_acceleration_measurement():
    with pytest.raises(ValueError, match="not a state of the constant-velocity model"):
        constant_velocity(0.1, 1.0, 1e-4, measure="acceleration")
    with pytest.raises(ValueError, match="not a state of the constant-velocity model"):
        constant_velocity(0.1, 1.0, 1e-4, measure=("position", "acceleration"))


def test_docstring_examples():
    failures, _ = doctest.testmod(imulib.models, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert failures == 0
