"""Property tests (hypothesis): the algebra on arbitrary inputs, and the compiled firmware
step under arbitrary, also non-finite, inputs — it never emits a non-finite command."""
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from symquad import attitude as att
from symquad import compiled, laws, params

finite = st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False, width=32)
anyfloat = st.one_of(st.floats(width=32), st.sampled_from([math.nan, math.inf, -math.inf, 0.0, -0.0]))
unit_quat = st.lists(st.floats(-1, 1, allow_nan=False), min_size=4, max_size=4).filter(
    lambda v: np.linalg.norm(v) > 1e-3).map(lambda v: np.array(v) / np.linalg.norm(v))


@given(unit_quat, unit_quat, unit_quat)
def test_quaternion_product_is_associative_and_keeps_the_norm(a, b, c):
    ab_c = att.quaternion_multiply(att.quaternion_multiply(a, b), c)
    a_bc = att.quaternion_multiply(a, att.quaternion_multiply(b, c))
    assert np.allclose(ab_c, a_bc, atol=1e-12)
    assert att.quaternion_norm(ab_c) == pytest.approx(1.0, abs=1e-12)


@given(unit_quat)
def test_rotation_of_a_quaternion_is_orthonormal(q):
    R = att.quaternion_to_rotation(q)
    assert np.allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-12)


@pytest.fixture(scope="module")
def controllers():
    return {law: compiled.load(law) for law in laws.LAWS}


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(law=st.sampled_from(laws.LAWS), meas=st.lists(anyfloat, min_size=7, max_size=7),
       ref=st.lists(anyfloat, min_size=9, max_size=9), u1=anyfloat, dt=anyfloat)
def test_compiled_step_never_emits_nan(controllers, law, meas, ref, u1, dt):
    c = controllers[law]
    c.reset()
    P = params.load()
    good = np.r_[att.euler_to_quaternion(0.1, 0.0, 0.0), 0.0, 0.0, 0.0]
    om0, s0 = c.step(good, laws.reference(law, (0.0, 0.0, 0.0)), P.mass * P.g, 0.0025)
    state0 = c.state.copy()
    n_ref = len(laws.MODULES[law].REF)
    om, status = c.step(meas, ref[:n_ref], u1, dt)
    assert np.all(np.isfinite(om))
    assert np.all(np.isfinite(c.state))
    if status > 1:  # rejected: the safe command, the state untouched (unless reset, README)
        w2 = (max(float(np.float32(u1)), 0.0) / (4 * P.b) if not status & 16
              else float(np.mean(np.float64(c.omega_last) ** 2)))
        assert np.allclose(om, math.sqrt(min(w2, P.omega_max ** 2)), rtol=1e-5, atol=1e-6)
        assert np.array_equal(c.state, state0)
    else:
        assert np.all(om >= 0) and np.all(om <= np.float32(P.omega_max) * (1 + 1e-6))
