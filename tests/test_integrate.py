"""The trapezoid integrator (imulib.integrate): exact where the rule is exact, checked inputs."""

import numpy as np
import pytest
import scipy.integrate

from imulib.integrate import trapezoid


def test_constant_acceleration_gives_the_closed_form_parabola():
    # a = const: v = a·t exactly; the trapezoid rule on the (linear) v gives p = a·t²/2 exactly.
    t = np.linspace(0.0, 40.0, 2001)
    v, p = trapezoid(t, np.full((t.size, 2), [0.02, -0.01]))
    np.testing.assert_allclose(v, np.outer(t, [0.02, -0.01]), rtol=0, atol=1e-13)
    np.testing.assert_allclose(p, np.outer(t**2 / 2, [0.02, -0.01]), rtol=0, atol=1e-11)


def test_uneven_timestamps_match_scipy():
    rng = np.random.default_rng(1)
    t = np.cumsum(rng.uniform(0.003, 0.007, 500))  # 3–7 ms steps, as the MinIMU-9 log
    a = rng.normal(size=500)
    v, p = trapezoid(t, a)
    ref_v = scipy.integrate.cumulative_trapezoid(a, t, initial=0)
    np.testing.assert_allclose(v, ref_v, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(
        p, scipy.integrate.cumulative_trapezoid(ref_v, t, initial=0), rtol=1e-12
    )


def test_bad_input_is_named():
    with pytest.raises(ValueError, match="t_s has 3 samples, a has 2"):
        trapezoid([0, 1, 2], [0, 0])
    with pytest.raises(ValueError, match="first bad step at index 1"):
        trapezoid([0, 1, 1], [0, 0, 0])
