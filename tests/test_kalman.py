"""Tests of imulib.kalman: the filter, its exact fast path, the steady state and consistency.

Where the expected numbers come from:

* filterpy 1.4.5's ``KalmanFilter`` predict/update loop (Joseph form, like ours) is the
  reference implementation. Two float64 implementations of the same recursion differ by
  rounding only, so states must agree to 1e-10 of each component's range.
* The fast path is checked against the plain recursion and against an independent evaluation of
  the constant-gain recursion (chunked matrix powers, ``chunked_reference`` below) to 1e-9 of each
  component's range over 200,000 steps.
* The steady state is checked against filterpy's gain after thousands of steps (the limit of
  the recursion) to 1e-12 relative, and its convergence rates against the spectral radius ρ of
  the closed loop: observable covariance errors contract like ρ^(2k), cross-covariances (the
  gains of unobservable states) like ρ^k (Anderson & Moore 1979, §4.4).
* Consistency: χ² bounds (Bar-Shalom et al. 2001, §5.4.2) on data drawn from the model.
"""

import doctest

import numpy as np
import pytest
from filterpy.kalman import KalmanFilter
from filterpy.kalman import update as filterpy_update

import imulib.kalman
from imulib import kalman
from imulib.models import constant_acceleration, constant_velocity

# --------------------------------------------------------------------------------------------
# Helpers
# --------------------------------------------------------------------------------------------


def filterpy_run(model, z, x0, P0):
    """filterpy's predict/update loop; returns x, P and K for every step."""
    kf = KalmanFilter(dim_x=model.n, dim_z=model.m)
    kf.F, kf.Q, kf.H, kf.R = (np.array(a) for a in (model.F, model.Q, model.H, model.R))
    kf.x = np.array(x0, dtype=float).reshape(-1, 1)
    kf.P = np.array(P0, dtype=float)
    N = len(z)
    xs, Ps, Ks = np.empty((N, model.n)), np.empty((N, model.n, model.n)), []
    for k in range(N):
        kf.predict()
        kf.update(z[k])
        xs[k], Ps[k] = kf.x[:, 0], kf.P
        Ks.append(kf.K.copy())
    return xs, Ps, np.array(Ks)


def simulate(model, runs, N, x0, P0, rng):
    """Truth and measurements drawn from the model itself: x0_true ~ N(x0, P0), then
    x[k] = F x[k-1] + w, z[k] = H x[k] + v (the filter's own assumptions).

    Each axis is a chain of integrators, so the truth is built from the highest derivative down
    by cumulative sums (each row of F only involves the same and higher derivatives)."""
    n, m = model.n, model.m
    L0, LQ, LR = (np.linalg.cholesky(a) for a in (P0, model.Q, model.R))
    start = x0 + rng.standard_normal((runs, n)) @ L0.T
    # Component-major (runs, n, N) so that every state's sequence is contiguous.
    W = np.ascontiguousarray(
        (rng.standard_normal((runs * N, n)) @ LQ.T).reshape(runs, N, n).transpose(0, 2, 1)
    )
    X = np.empty((runs, n, N))
    F, order = np.asarray(model.F), model.order
    for axis in range(model.axes):
        for i in reversed(range(axis * order, (axis + 1) * order)):
            step = W[:, i]
            for j in range(i + 1, (axis + 1) * order):
                step[:, 0] += F[i, j] * start[:, j]
                step[:, 1:] += F[i, j] * X[:, j, :-1]
            X[:, i] = start[:, i : i + 1] + np.cumsum(step, axis=1)
    V = (rng.standard_normal((runs * N, m)) @ LR.T).reshape(runs, N, m)
    Z = np.matmul(model.H, X).transpose(0, 2, 1) + V
    return X.transpose(0, 2, 1), Z


def chunked_reference(A, K, z, x_start, chunk=400):
    """x[k] = A x[k-1] + K z[k], x[-1] = x_start, evaluated by chunks and matrix powers.

    Independent of imulib's engine: inside each chunk the zero-start response is stepped for
    all chunks at once; chunk starts are then chained with A^chunk, and A^(j+1) s added back.
    """
    N, n = len(z), A.shape[0]
    C = -(-N // chunk)
    u = np.zeros((C * chunk, n))
    u[:N] = z @ K.T
    U = u.reshape(C, chunk, n)
    Y = np.empty_like(U)
    y = np.zeros((C, n))
    for j in range(chunk):
        y = y @ A.T + U[:, j]
        Y[:, j] = y
    powers = np.empty((chunk, n, n))
    powers[0] = A
    for j in range(1, chunk):
        powers[j] = A @ powers[j - 1]
    starts = np.empty((C, n))
    starts[0] = x_start
    for c in range(1, C):
        starts[c] = powers[-1] @ starts[c - 1] + Y[c - 1, -1]
    X = Y + np.matmul(powers, starts.T).transpose(2, 0, 1)  # + A^(j+1) s_c
    return X.reshape(-1, n)[:N]


def assert_close_to_range(actual, expected, rtol):
    """|actual - expected| <= rtol * (range of each state component of expected)."""
    span = np.ptp(expected, axis=0)
    err = np.max(np.abs(actual - expected), axis=0)
    assert np.all(err <= rtol * span), (err / span).max()


def thesis_cv(axes=2, **kw):
    # 50 Hz (the LSM303 library's default ODR); velocity noise 1 cm/s; q = 0.01 m²/s³.
    return constant_velocity(0.02, 1e-2, 1e-4, axes=axes, **kw)


def thesis_ca(axes=2, **kw):
    # acceleration noise 10 mg-ish (0.1 m/s²); q = 0.1 m²/s⁵.
    return constant_acceleration(0.02, 1e-1, 1e-2, axes=axes, **kw)


def data_for(model, N, seed):
    rng = np.random.default_rng(seed)
    x0 = np.zeros(model.n)
    P0 = np.eye(model.n)
    _, Z = simulate(model, 1, N, x0, P0, rng)
    return Z[0], x0, P0


# --------------------------------------------------------------------------------------------
# Against filterpy
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("build", [thesis_cv, thesis_ca])
def test_equals_filterpy_on_thesis_models(build):
    model = build()
    z, x0, P0 = data_for(model, 2000, seed=1)
    xs, Ps, Ks = filterpy_run(model, z, x0, P0)
    for method, used in (("recursive", "recursive"), ("auto", "steady-state")):
        result = kalman.run(model, z, x0=x0, P0=P0, method=method)
        assert result.method == used
        assert_close_to_range(result.x, xs, 1e-10)
        np.testing.assert_allclose(result.P, Ps, rtol=1e-9, atol=1e-12 * np.abs(Ps).max())
        np.testing.assert_allclose(result.K, Ks, rtol=0, atol=1e-10 * np.abs(Ks).max())


def test_equals_filterpy_with_position_measured():
    model = constant_velocity(0.1, 0.5, 0.01, axes=1, measure="position")
    z, x0, P0 = data_for(model, 1000, seed=2)
    xs, Ps, _ = filterpy_run(model, z, x0, P0)
    result = kalman.run(model, z, x0=x0, P0=P0)
    assert_close_to_range(result.x, xs, 1e-10)
    np.testing.assert_allclose(result.P, Ps, rtol=1e-9)


def test_innovation_and_nis_definitions():
    model = thesis_cv()
    z, x0, P0 = data_for(model, 500, seed=3)
    r = kalman.run(model, z, x0=x0, P0=P0)
    x_prev = np.vstack([x0, r.x[:-1]])
    nu = z - x_prev @ (model.H @ model.F).T
    np.testing.assert_allclose(r.innovation, nu, rtol=0, atol=1e-13)
    nis = np.einsum("ki,kij,kj->k", nu, np.linalg.inv(r.S), nu)
    np.testing.assert_allclose(r.nis, nis, rtol=1e-10)
    assert np.all(r.nis_dof == model.m)
    # S = H P⁻ Hᵀ + R with P⁻ = F P Fᵀ + Q from the previous posterior.
    P_prev = np.concatenate([P0[None], r.P[:-1]])
    P_prior = model.F @ P_prev @ model.F.T + model.Q
    np.testing.assert_allclose(r.S, model.H @ P_prior @ model.H.T + model.R, rtol=1e-12)


# --------------------------------------------------------------------------------------------
# The fast path
# --------------------------------------------------------------------------------------------


def cv_position(axes):
    return thesis_cv(axes=axes, measure="position")


def ca_position(axes):
    return thesis_ca(axes=axes, measure="position")


@pytest.mark.parametrize(
    ("build", "axes", "head", "N"),
    [
        (thesis_cv, 1, 400, 200_000),
        (thesis_cv, 2, 400, 200_000),
        (thesis_cv, 3, 400, 200_000),
        (thesis_ca, 1, 400, 200_000),
        (thesis_ca, 2, 400, 200_000),
        (thesis_ca, 3, 400, 200_000),
        # Measuring position couples each axis's states into one block of A, which the fast path
        # triangularises by a Schur decomposition: exercise that branch too.
        (cv_position, 2, 600, 100_000),
        (ca_position, 1, 1500, 100_000),
    ],
)
def test_fast_path_equals_recursion_on_long_record(build, axes, head, N):
    model = build(axes=axes)
    z, x0, P0 = data_for(model, N, seed=10 + axes)
    if "x" in model.measurement_names:
        # Truth drawn from the Wiener model wanders to ~1e7 m in 2000 s; measuring such a
        # position, any two float64 evaluations (even two orderings of the plain loop) differ by
        # ε·1e7 in every innovation. Use a bounded motion instead: 10 m swings, 60 s period.
        t = np.arange(N) * model.dt
        rng = np.random.default_rng(axes)
        z = 10.0 * np.sin(2 * np.pi * t / 60.0)[:, None] + rng.normal(0, 1e-2, z.shape)
    fast = kalman.run(model, z, x0=x0, P0=P0)
    assert fast.method == "steady-state"
    assert fast.gain_converged_at is not None and fast.gain_converged_at < head // 2

    # Plain recursion over the transient, until its gain has settled...
    rec = kalman.run(model, z[:head], x0=x0, P0=P0, method="recursive")
    assert_close_to_range(fast.x[:head], rec.x, 1e-9)
    K_end = rec.K[-1]
    # ...to a fixed point: the covariance recursion (data independent) repeats this gain.
    assert np.linalg.norm(rec.K[-2] - K_end) <= 1e-14 * np.linalg.norm(K_end)
    np.testing.assert_allclose(fast.K_steady, K_end, rtol=1e-12, atol=1e-15)
    # Then the constant-gain recursion, evaluated independently of imulib's engine.
    A = (np.eye(model.n) - K_end @ model.H) @ model.F
    ref = chunked_reference(A, K_end, z[head:], rec.x[-1])
    assert_close_to_range(fast.x, np.vstack([rec.x, ref]), 1e-9)


def test_fast_path_matches_recursion_midway():
    # A direct check against the plain recursion, for a slowly converging filter (ρ ≈ 0.986:
    # a transient of ~2000 steps, twice as long as a thesis run of 2000 iterations).
    model = constant_acceleration(0.02, 1e-4, 1e-2, axes=1)
    z, x0, P0 = data_for(model, 4000, seed=4)
    fast = kalman.run(model, z, x0=x0, P0=P0)
    rec = kalman.run(model, z, x0=x0, P0=P0, method="recursive")
    assert fast.method == "steady-state" and fast.gain_converged_at > 1000
    assert_close_to_range(fast.x, rec.x, 1e-9)
    np.testing.assert_allclose(fast.P, rec.P, rtol=1e-9)
    np.testing.assert_allclose(fast.K, rec.K, rtol=0, atol=1e-13)
    np.testing.assert_allclose(fast.nis, rec.nis, rtol=1e-8)
    np.testing.assert_allclose(fast.std, rec.std, rtol=1e-9)
    assert fast.gain_converged_at == rec.gain_converged_at


@pytest.mark.parametrize("pole", [1.0, 0.64174243, -0.5, 0.999999, 0.93 + 0.06j, 1.0002, 0.0])
@pytest.mark.parametrize("runs, steps", [(1, 70_000), (3, 1000), (2, 37), (1, 5)])
def test_blocked_first_order_equals_step_by_step(pole, runs, steps):
    # The fast path's first-order recursions y[k] = a y[k-1] + u[k] run in rows of ROW steps
    # (a matrix product) chained by a^ROW: the same sum Σ a^(k-j) u[j] grouped differently.
    # For |a| ≤ 1 no partial sum exceeds Σ|u|, so the two differ by a few hundred ε of the
    # range at most (|a| > 1 and short records take the step-by-step path: equal).
    # Written into a strided view of a larger array, as the engine does.
    from imulib.kalman import exact

    rng = np.random.default_rng(27)
    dtype = complex if isinstance(pole, complex) else float
    drive = (rng.normal(size=(runs, steps)) + 0.05).astype(dtype)
    start = rng.normal(size=runs).astype(dtype)
    ref = np.empty_like(drive)
    y = start.copy()
    for k in range(steps):
        y = pole * y + drive[:, k]
        ref[:, k] = y
    big = np.zeros((runs, 3, steps + 2), dtype=dtype)
    exact._first_order(pole, drive.copy(), start, big[:, 1, 1:-1])
    span = max(np.ptp(ref.real), 1e-300)
    assert np.max(np.abs(big[:, 1, 1:-1] - ref)) <= 1e-13 * span
    assert not big[:, [0, 2]].any() and not big[:, 1, [0, -1]].any()  # nothing else written


def test_fast_path_does_not_depend_on_the_block_length(monkeypatch):
    # The tail is evaluated block by block, each first-order recursion carrying its state
    # across the boundary exactly: blocks of another length must give the same numbers
    # to rounding (ragged last block included).
    from imulib.kalman import exact

    model = thesis_ca(axes=2)
    z, x0, P0 = data_for(model, 3 * exact.BLOCK + 123, seed=27)
    default = kalman.run(model, z, x0=x0, P0=P0)
    monkeypatch.setattr(exact, "BLOCK", 4096 + 16 * 7 + 3)
    other = kalman.run(model, z, x0=x0, P0=P0)
    assert_close_to_range(other.x, default.x, 1e-13)
    np.testing.assert_allclose(other.nis, default.nis, rtol=1e-10)


@pytest.mark.parametrize(
    ("build", "axes", "runs"),
    [(thesis_cv, 1, 1), (thesis_cv, 2, 1), (thesis_ca, 2, 1), (thesis_ca, 3, 1), (thesis_ca, 2, 4)],
)
def test_compiled_tail_equals_the_numpy_engine(monkeypatch, build, axes, runs):
    # The compiled loop (one pass per axis, numba) adds the terms of the NumPy engine in its
    # order, but runs each first-order recursion step by step where the engine groups it in
    # rows of ROW steps (a few ε apart, test_blocked_first_order_equals_step_by_step): both
    # must agree to 1e-12 of each state's range, on a simulated record (the model's own
    # noise) and on a synthetic ramp with a step, one run and a batch; the axes on two
    # threads give the numbers of one thread to the bit.
    from imulib.kalman import exact

    model = build(axes=axes)
    z, x0, P0 = data_for(model, 150_000, seed=40 + axes)
    ramp = np.linspace(0.0, 3.0, z.shape[0])[:, None] + (np.arange(z.shape[0]) > 90_000)[:, None]
    for record in (z, ramp + 0.01 * z):
        Z = np.stack([record * (1 + 0.1 * r) for r in range(runs)])

        def filtered(compiled, threads, Z=Z):
            monkeypatch.setattr(exact, "COMPILED", compiled)
            monkeypatch.setattr(exact, "THREADS", threads)
            return kalman.run_many(model, Z, x0=x0, P0=P0)

        numpy_engine, one, two = filtered(False, 1), filtered(True, 1), filtered(True, 2)
        assert numpy_engine.method == one.method == "steady-state"
        for r in range(runs):
            assert_close_to_range(one.x[r], numpy_engine.x[r], 1e-12)
            assert_close_to_range(one.innovation[r], numpy_engine.innovation[r], 1e-12)
        np.testing.assert_allclose(one.nis, numpy_engine.nis, rtol=1e-10, atol=1e-12)
        for field in ("x", "innovation", "nis"):
            np.testing.assert_array_equal(getattr(two, field), getattr(one, field))


def test_constant_gain_groups_and_components():
    # The thesis's models split into one independent group per axis (states and measurement),
    # each a chain of single-state components; measuring position couples an axis's states
    # into one component. Dependencies come first (SCCs of A's graph, against scipy's).
    import scipy.sparse
    import scipy.sparse.csgraph

    from imulib.kalman import exact

    ss = kalman.steady_state(thesis_ca(axes=2))
    H, F = thesis_ca(axes=2).H, thesis_ca(axes=2).F
    groups = exact._groups(ss.A, ss.K, H @ F)
    assert [(g[0].tolist(), g[1].tolist()) for g in groups] == [([0, 1, 2], [0]), ([3, 4, 5], [1])]
    rng = np.random.default_rng(3)
    for _ in range(200):
        d = int(rng.integers(1, 9))
        A = rng.normal(size=(d, d)) * (rng.random((d, d)) < 0.3)
        comps = exact._topological_components(A)
        _, labels = scipy.sparse.csgraph.connected_components(
            scipy.sparse.csr_array((A != 0).T.astype(np.int8)), directed=True, connection="strong"
        )
        assert sorted(np.concatenate(comps).tolist()) == list(range(d))
        for c in comps:
            assert len(set(labels[c].tolist())) == 1 and np.sum(labels == labels[c[0]]) == len(c)
        position = {int(i): k for k, c in enumerate(comps) for i in c}
        for i, j in zip(*np.nonzero(A), strict=True):
            assert position[int(j)] <= position[int(i)]  # state i depends on j: j not later


def test_steady_arrays_are_constant_after_convergence():
    model = thesis_cv()
    z, x0, P0 = data_for(model, 5000, seed=5)
    r = kalman.run(model, z, x0=x0, P0=P0)
    h = r.gain_converged_at
    assert r.P.shape == (5000, 4, 4) and r.K.shape == (5000, 4, 2) and r.S.shape == (5000, 2, 2)
    # From gain_converged_at on, each step changes the gain by at most 64 ε (relative) for the
    # few steps before the switch, so it stays within 10 x 64 ε of K_steady; later it is K_steady.
    change = np.linalg.norm(r.K[h:] - r.K_steady, axis=(1, 2)) / np.linalg.norm(r.K_steady)
    assert np.all(change <= kalman.GAIN_CHANGE_RTOL * 10)
    assert np.all(r.K[-1000:] == r.K_steady) and np.all(r.S[-1000:] == r.S_steady)
    with pytest.raises(ValueError, match="read-only"):
        r.P[0, 0, 0] = 1.0
    np.testing.assert_allclose(r.std, np.sqrt(np.diagonal(r.P, axis1=1, axis2=2)), rtol=1e-15)
    idx = [0, 10, 4999]
    np.testing.assert_allclose(r.K_norm[idx], [np.linalg.norm(r.K[i], 2) for i in idx])
    np.testing.assert_allclose(r.P_norm[idx], [np.linalg.norm(r.P[i], 2) for i in idx])


def test_covariance_stays_symmetric_psd_over_882472_steps():
    # The thesis's record length, on the fast path. The covariance recursion does not depend on
    # the data, so zero measurements exercise the full P sequence.
    N = 882_472
    model = thesis_cv()
    r = kalman.run(model, np.zeros((N, 2)), x0=np.zeros(4), P0=np.eye(4))
    assert r.method == "steady-state"
    P = r.P
    assert P.shape == (N, 4, 4)
    assert np.array_equal(P, np.swapaxes(P, 1, 2))
    assert not P[:, :2, 2:].any()  # the axes stay uncoupled
    for a in (0, 2):  # each axis's 2 x 2 block: positive diagonal and determinant
        pxx, pxv, pvv = P[:, a, a], P[:, a, a + 1], P[:, a + 1, a + 1]
        assert np.all(pxx > 0) and np.all(pvv > 0)
        assert np.all(pxx * pvv - pxv**2 >= -1e-12 * pxx * pvv)
        # Position (unobservable) variance never decreases after the first update; velocity
        # variance settles to the steady state.
        assert np.all(np.diff(pxx[1:]) >= 0)
    ss = kalman.steady_state(model)
    np.testing.assert_allclose(P[-1, 1, 1], ss.P_posterior[1, 1], rtol=1e-12)


# --------------------------------------------------------------------------------------------
# Steady state
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "model",
    [
        thesis_cv(),
        thesis_ca(),
        constant_velocity(0.02, 1e-2, 1e-4, axes=1, measure="position"),
        constant_acceleration(0.1, 1.0, 1e-2, axes=1, measure="velocity"),
        constant_acceleration(0.1, 1.0, 1e-2, axes=1, measure="position", q_form="discrete"),
    ],
    ids=["cv-velocity", "ca-acceleration", "cv-position", "ca-velocity", "ca-position-dwpa"],
)
def test_steady_state_gain_is_limit_of_filterpy(model):
    ss = kalman.steady_state(model)
    N = 800  # several times what gain_convergence_step reports for each of these models
    _, Ps, Ks = filterpy_run(model, np.zeros((N, model.m)), np.zeros(model.n), np.eye(model.n))
    np.testing.assert_allclose(ss.K, Ks[-1], rtol=0, atol=1e-12 * np.abs(ss.K).max())
    finite = np.isfinite(ss.P_posterior)
    np.testing.assert_allclose(
        ss.P_posterior[finite], Ps[-1][finite], rtol=0, atol=1e-12 * np.abs(Ps[-1][finite]).max()
    )
    # The NaN block is exactly the pairs of unobservable states, whose variance has no limit.
    unobs = [model.state_names.index(s) for s in ss.unobservable_states]
    expected = np.zeros((model.n, model.n), dtype=bool)
    expected[np.ix_(unobs, unobs)] = True
    np.testing.assert_array_equal(~finite, expected)
    np.testing.assert_allclose(ss.A, (np.eye(model.n) - ss.K @ model.H) @ model.F, rtol=1e-15)


def test_unobservable_states_have_non_zero_steady_gain():
    # The position of the velocity-measured model is unobservable, yet a velocity innovation
    # still corrects it through the position-velocity covariance: its gain tends to a constant.
    ss = kalman.steady_state(constant_velocity(0.02, 1e-2, 1e-4, axes=1))
    assert ss.unobservable_states == ("x",) and ss.rank == 1
    assert ss.K[0, 0] > 0.01 * ss.K[1, 0]
    ss = kalman.steady_state(thesis_ca(axes=1))
    assert ss.unobservable_states == ("x", "vx")
    assert np.all(ss.K[:2, 0] > 0)


@pytest.mark.parametrize(
    "model",
    [
        thesis_cv(axes=1),
        thesis_ca(axes=1),
        constant_velocity(0.02, 1e-2, 1e-4, axes=1, measure="position"),
    ],
    ids=["cv-velocity", "ca-acceleration", "cv-position"],
)
def test_gain_convergence_step_agrees_with_filterpy(model):
    ss = kalman.steady_state(model)
    P0 = np.eye(model.n)
    step = kalman.gain_convergence_step(model, P0)
    _, _, Ks = filterpy_run(model, np.zeros((step + 50, 1)), np.zeros(model.n), P0)
    err = np.linalg.norm(Ks - ss.K, axis=(1, 2)) / np.linalg.norm(ss.K)
    assert err[step] <= 1e-12 < err[step - 1]
    # From a large P0 the first updates forget it: the count saturates (the unobservable
    # states' variance does not enter any gain at all).
    counts = {kalman.gain_convergence_step(model, s * P0) for s in (1e2, 1e4, 1e6)}
    assert len(counts) == 1
    # A stricter tolerance needs more steps.
    assert kalman.gain_convergence_step(model, P0, rtol=1e-6) < step


def test_gain_errors_contract_like_rho_and_rho_squared():
    # CV with velocity measured: observable velocity, unobservable position.
    model = constant_velocity(0.02, 1e-4, 1e-2, axes=1)  # ρ ≈ 0.986, so many steps to fit
    ss = kalman.steady_state(model)
    rho = ss.convergence_factor
    r = kalman.run(model, np.zeros(3000), x0=np.zeros(2), P0=np.eye(2), method="recursive")
    for i, power in ((1, 2), (0, 1)):
        err = np.abs(r.K[:, i, 0] - ss.K[i, 0]) / abs(ss.K[i, 0])
        fit = np.flatnonzero((err > 1e-11) & (err < 1e-4))
        assert len(fit) > 100
        slope = np.polyfit(fit, np.log(err[fit]), 1)[0]
        assert np.exp(slope) == pytest.approx(rho**power, abs=1e-4)


def test_variance_growth_exponents_of_unobservable_states():
    # After convergence P[k] = A P[k-1] Aᵀ + C with A = (I - K H) F. In observability
    # coordinates the unobservable block obeys P_uu[k+1] = F_uu P_uu[k] F_uuᵀ + D with D constant.
    # CV, velocity measured: F_uu = 1, so var(x) = P_xx[h] + D (k - h): exponent 1.
    # Wiener, acceleration measured: F_uu = [[1, Δt], [0, 1]] on (x, vx): var(vx) grows like
    # D_vv k (exponent 1), and var(x) ≈ Δt² D_vv Σ j² ≈ Δt² D_vv k³ / 3 (exponent 3).
    # With P0 = 0 nothing else contributes; the fitted slope over the second half of 200,000
    # steps differs from the asymptote by O(1/k), far inside ±0.05.
    N = 200_000
    late = slice(N // 2, None)
    t = np.log(np.arange(1, N + 1) * 0.02)[late]
    cases = [
        (thesis_cv(axes=1), {"x": 1.0, "vx": 0.0}),
        (thesis_ca(axes=1), {"x": 3.0, "vx": 1.0, "ax": 0.0}),
    ]
    for model, expected in cases:
        r = kalman.run(model, np.zeros(N), x0=np.zeros(model.n), P0=np.zeros((model.n, model.n)))
        for name, exponent in expected.items():
            var = r.std[late, model.state_names.index(name)] ** 2
            slope = np.polyfit(t, np.log(var), 1)[0]
            assert slope == pytest.approx(exponent, abs=0.05), name
    # With P0 = I instead, the initial velocity error of the Wiener model is never corrected.
    # The gain does not depend on P0 once converged, so the two runs' position variances differ
    # by F_uu^j ΔP_uu F_uuᵀ^j: var(x0) + 2 cov(x0, v0) t + var(v0) t², exponent 2.
    model = thesis_ca(axes=1)
    zeros = kalman.run(model, np.zeros(N), x0=np.zeros(3), P0=np.zeros((3, 3)))
    ones = kalman.run(model, np.zeros(N), x0=np.zeros(3), P0=np.eye(3))
    extra = ones.std[late, 0] ** 2 - zeros.std[late, 0] ** 2
    slope = np.polyfit(t, np.log(extra), 1)[0]
    assert slope == pytest.approx(2.0, abs=0.05)


# --------------------------------------------------------------------------------------------
# Batch
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("method", ["auto", "recursive"])
def test_run_many_equals_run(method):
    model = thesis_ca()
    rng = np.random.default_rng(6)
    x0 = rng.standard_normal((3, model.n))
    P0 = np.eye(model.n)
    _, Z = simulate(model, 3, 600, np.zeros(model.n), P0, rng)
    batch = kalman.run_many(model, Z, x0=x0, P0=P0, method=method)
    assert batch.x.shape == (3, 600, 6) and batch.nis.shape == (3, 600)
    assert batch.method == ("steady-state" if method == "auto" else "recursive")
    for i in range(3):
        single = kalman.run(model, Z[i], x0=x0[i], P0=P0, method=method)
        assert_close_to_range(batch.x[i], single.x, 1e-12)
        np.testing.assert_allclose(batch.nis[i], single.nis, rtol=1e-10)
        np.testing.assert_allclose(batch.innovation[i], single.innovation, atol=1e-13)
    np.testing.assert_allclose(batch.P, single.P, rtol=1e-14)


# --------------------------------------------------------------------------------------------
# Missing measurements
# --------------------------------------------------------------------------------------------


def test_nan_rows_skip_the_update_like_filterpy():
    model = thesis_cv()
    z, x0, P0 = data_for(model, 300, seed=7)
    z[[10, 11, 200]] = np.nan  # whole rows missing
    z[50, 0] = np.nan  # one component missing
    r = kalman.run(model, z, x0=x0, P0=P0)
    assert r.method == "recursive"
    np.testing.assert_array_equal(r.nan_steps, [10, 11, 50, 200])
    assert r.nis_dof[10] == 0 and r.nis_dof[50] == 1 and r.nis_dof[0] == 2
    assert np.isnan(r.nis[10]) and np.all(np.isnan(r.innovation[10]))
    assert np.isnan(r.innovation[50, 0]) and np.isfinite(r.innovation[50, 1])
    assert not r.K[10].any() and not r.K[50][:, 0].any()

    # filterpy: update(None) keeps the prediction; a partial row is an update with the
    # measured rows of H and R only.
    kf = KalmanFilter(dim_x=4, dim_z=2)
    kf.F, kf.Q, kf.H, kf.R = (np.array(a) for a in (model.F, model.Q, model.H, model.R))
    kf.x, kf.P = x0.reshape(-1, 1).copy(), P0.copy()
    for k in range(len(z)):
        kf.predict()
        finite = np.isfinite(z[k])
        if finite.all():
            kf.update(z[k])
        elif finite.any():
            H, R = model.H[finite], model.R[np.ix_(finite, finite)]
            kf.x, kf.P = filterpy_update(kf.x, kf.P, z[k][finite], np.array(R), np.array(H))
        else:
            kf.update(None)
        np.testing.assert_allclose(r.x[k], kf.x[:, 0], rtol=0, atol=1e-12)
        np.testing.assert_allclose(r.P[k], kf.P, rtol=1e-10, atol=1e-15)


def test_steady_state_method_refuses_nan():
    model = thesis_cv()
    z = np.zeros((100, 2))
    z[5] = np.nan
    with pytest.raises(ValueError, match="without NaN"):
        kalman.run(model, z, x0=np.zeros(4), P0=np.eye(4), method="steady-state")


# --------------------------------------------------------------------------------------------
# Consistency
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("measure", ["position", "velocity"])
def test_nees_nis_whiteness_on_own_model_and_with_wrong_q(measure):
    # Truth drawn from the model; the filter with the true q must pass, a q off by 100x in
    # either direction must fail (too pessimistic: NEES low; too optimistic: NEES high).
    rng = np.random.default_rng(8)
    dt, q, r = 0.1, 0.5, 0.01
    true_model = constant_velocity(dt, q, r, measure=measure)
    x0, P0 = np.zeros(4), np.diag([1.0, 0.1, 1.0, 0.1])
    X, Z = simulate(true_model, 100, 400, x0, P0, rng)

    batch = kalman.run_many(true_model, Z, x0=x0, P0=P0)
    ne = kalman.nees(X, batch)
    assert ne.runs == 100 and ne.dof == 4 and ne.mean.shape == (400,)
    assert ne.lower < 4.0 < ne.upper
    assert ne.consistent and ne.fraction_inside >= 0.9
    assert kalman.nis(batch).consistent
    single = kalman.run(true_model, Z[0], x0=x0, P0=P0)
    assert kalman.nis(single).consistent

    for factor in (100.0, 0.01):
        wrong = constant_velocity(dt, q * factor, r, measure=measure)
        ne = kalman.nees(X, kalman.run_many(wrong, Z, x0=x0, P0=P0))
        assert not ne.consistent and ne.fraction_inside < 0.5
        single = kalman.run(wrong, Z[0], x0=x0, P0=P0)
        assert not kalman.nis(single).consistent


@pytest.mark.parametrize("measure", ["position", "velocity"])
def test_innovations_white_only_for_the_right_q(measure):
    # An optimal filter's innovations are white (Bar-Shalom et al. 2001, §5.4.2). A q 100x too
    # small makes the filter lag the data, and its innovations strongly correlated.
    rng = np.random.default_rng(12)
    dt, q, r = 0.1, 0.5, 0.01
    x0, P0 = np.zeros(4), np.diag([1.0, 0.1, 1.0, 0.1])
    _, Z = simulate(constant_velocity(dt, q, r, measure=measure), 1, 5000, x0, P0, rng)
    right = kalman.run(constant_velocity(dt, q, r, measure=measure), Z[0], x0=x0, P0=P0)
    assert kalman.whiteness(right).white
    lagging = kalman.run(constant_velocity(dt, q / 100, r, measure=measure), Z[0], x0=x0, P0=P0)
    w = kalman.whiteness(lagging)
    assert not w.white and np.all(w.autocorrelation[0] > 5 * w.bound)


def test_nees_bounds_are_chi2_quantiles():
    # scipy.stats.chi2 at 200 dof (50 runs x 4 states): 162.728 and 241.058 (2.5 % / 97.5 %).
    from scipy.stats import chi2

    model = thesis_cv()
    rng = np.random.default_rng(9)
    X, Z = simulate(model, 50, 20, np.zeros(4), np.eye(4), rng)
    ne = kalman.nees(X, kalman.run_many(model, Z, x0=np.zeros(4), P0=np.eye(4)))
    assert ne.lower == pytest.approx(chi2.ppf(0.025, 200) / 50, rel=1e-12)
    assert ne.upper == pytest.approx(chi2.ppf(0.975, 200) / 50, rel=1e-12)
    # A single run's NEES is also accepted, as one Monte Carlo run.
    one = kalman.run(model, Z[0], x0=np.zeros(4), P0=np.eye(4))
    assert kalman.nees(X[0], one).runs == 1


def test_whiteness_statistics():
    model = thesis_cv(axes=1)
    z, x0, P0 = data_for(model, 4000, seed=11)
    w = kalman.whiteness(kalman.run(model, z, x0=x0, P0=P0), max_lag=10)
    assert w.autocorrelation.shape == (10, 1)
    assert w.bound == pytest.approx(1.959963984540054 / np.sqrt(4000), rel=1e-12)
    assert np.all(np.abs(w.autocorrelation) <= 1.0)
    assert w.fraction_inside[0] >= 0.7


# --------------------------------------------------------------------------------------------
# Bad input
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"x0": np.zeros(3)}, ValueError, "x0 must have shape"),
        ({"x0": np.zeros((4, 1))}, ValueError, "x0 must have shape"),
        ({"x0": np.full(4, np.nan)}, ValueError, "x0 must be finite"),
        ({"P0": np.eye(3)}, ValueError, "P0 must have shape"),
        ({"P0": np.triu(np.ones((4, 4)))}, ValueError, "P0 must be symmetric"),
        ({"P0": -np.eye(4)}, ValueError, "positive semi-definite"),
        ({"P0": np.full((4, 4), np.nan)}, ValueError, "P0 must be finite"),
        ({"z": np.zeros((10, 3))}, ValueError, r"z must have shape \(N, 2\)"),
        ({"z": np.zeros(10)}, ValueError, "1-D z is allowed only"),
        ({"z": np.zeros((10, 2, 1))}, ValueError, "z must have shape"),
        ({"z": np.zeros((0, 2))}, ValueError, "at least one"),
        ({"z": np.array([[0.0, np.inf]])}, ValueError, "inf"),
        ({"method": "fast"}, ValueError, "method must be one of"),
        ({"model": "cv"}, TypeError, "StateSpaceModel"),
    ],
)
def test_run_bad_input(kwargs, error, match):
    args = {"model": thesis_cv(), "z": np.zeros((10, 2)), "x0": np.zeros(4), "P0": np.eye(4)}
    args.update(kwargs)
    with pytest.raises(error, match=match):
        kalman.run(args.pop("model"), args.pop("z"), **args)


def test_run_many_bad_input():
    model = thesis_cv()
    Z = np.zeros((3, 10, 2))
    with pytest.raises(ValueError, match=r"Z must have shape \(runs, N, 2\)"):
        kalman.run_many(model, np.zeros((10, 2)), x0=np.zeros(4), P0=np.eye(4))
    with pytest.raises(ValueError, match=r"x0 must have shape \(4,\) or \(3, 4\)"):
        kalman.run_many(model, Z, x0=np.zeros((2, 4)), P0=np.eye(4))
    Z[1, 2, 0] = np.nan
    with pytest.raises(ValueError, match="Z must be finite"):
        kalman.run_many(model, Z, x0=np.zeros(4), P0=np.eye(4))


def test_consistency_bad_input():
    model = thesis_cv()
    r = kalman.run(model, np.zeros((10, 2)), x0=np.zeros(4), P0=np.eye(4))
    with pytest.raises(ValueError, match="x_true must have the shape"):
        kalman.nees(np.zeros((10, 3)), r)
    with pytest.raises(ValueError, match="alpha"):
        kalman.nis(r, alpha=1.5)
    with pytest.raises(ValueError, match="max_lag"):
        kalman.whiteness(r, max_lag=10)
    batch = kalman.run_many(model, np.zeros((2, 10, 2)), x0=np.zeros(4), P0=np.eye(4))
    with pytest.raises(TypeError, match="single run"):
        kalman.whiteness(batch)
    # q = 0 and P0 = 0: the state is known exactly, P = 0 at every step.
    singular = kalman.run(
        constant_velocity(0.1, 0.0, 1e-2), np.zeros((10, 2)), x0=np.zeros(4), P0=np.zeros((4, 4))
    )
    with pytest.raises(ValueError, match="positive-definite"):
        kalman.nees(np.zeros((10, 4)), singular)


def test_steady_state_bad_input():
    # q = 0: nothing drives the state, the gain decays like 1/k and never settles.
    with pytest.raises(ValueError, match="no stabilising Riccati solution"):
        kalman.steady_state(constant_velocity(0.1, 0.0, 1e-2, axes=1, measure="position"))
    with pytest.raises(ValueError, match="rtol"):
        kalman.gain_convergence_step(thesis_cv(), np.eye(4), rtol=0.0)
    with pytest.raises(ValueError, match="P0 must have shape"):
        kalman.gain_convergence_step(thesis_cv(), np.eye(2))
    with pytest.raises(TypeError, match="StateSpaceModel"):
        kalman.steady_state(None)


def test_docstring_examples():
    failures, _ = doctest.testmod(imulib.kalman, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert failures == 0


def test_precision_warnings_flag_a_p0_or_q_beyond_float64():
    # float64 keeps ~16 digits: P0 or Q per step over 1e12 × r is flagged, with the ratio.
    model = constant_acceleration(0.1, 1e-3, 1e-2, axes=1)
    assert kalman.precision_warnings(model, 1.0, 1e-3) == []
    (p0,) = kalman.precision_warnings(model, 1e300, 1e-3, names=("--p0", "--q"))
    assert p0.startswith("--p0 1e+300 is 1e+302 × the measurement variance r = 0.01")
    noisy = constant_acceleration(0.1, 1e300, 1e-2, axes=1)
    (q,) = kalman.precision_warnings(noisy, 1.0, 1e300)
    assert q.startswith("q 1e+300 gives a process noise per step")
