"""Property-based: random finite inputs never give non-finite outputs."""

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from dcmimu import Params, estimate

finite = st.floats(min_value=-1e3, max_value=1e3, allow_nan=False, allow_infinity=False)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(gyr=arrays(np.float64, (40, 3), elements=finite), acc=arrays(np.float64, (40, 3), elements=finite),
       dt=arrays(np.float64, 40, elements=st.floats(min_value=1e-4, max_value=0.1)),
       paper=st.booleans())
def test_outputs_finite_for_finite_inputs(gyr, acc, dt, paper):
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = estimate(gyr, acc, dt=dt, params=Params.paper() if paper else Params(), cov=True)
    for name in ("quat", "roll", "pitch", "yaw", "bias", "bias_std", "dcm", "cov"):
        assert np.isfinite(getattr(res, name)).all(), name
    assert np.allclose(np.linalg.norm(res.quat, axis=1), 1.0)
    assert np.linalg.eigvalsh(res.cov).min() > -1e-9 * np.abs(res.cov).max()


def test_quaternion_stays_unit_at_a_pitch_of_90_degrees_with_a_tiny_rate():
    """Found by the test above: the first sample (1, 0, 0) m/s² puts c at a pitch of 90°, a rate
    of 1e-159 rad/s then leaves the yaw's two components near 1e-160, whose squares underflow
    (subnormal, a few digits): the yaw's cosine and sine came out of unit length by 2e-4, the
    quaternion by 3e-5. They are scaled before they are squared."""
    import warnings

    g = np.full((40, 3), 2.84716038e-159)
    a = np.zeros((40, 3))
    a[0, 0] = 1.0
    for params in (Params(), Params.paper()):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            res = estimate(g, a, dt=np.full(40, 0.03125), params=params)
        assert np.abs(np.linalg.norm(res.quat, axis=1) - 1.0).max() < 1e-12
