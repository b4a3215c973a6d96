import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from commonupproad.game.fixed_point import dequantize, quantize, quantize_reference

RES = np.array([0.01, 0.01, 0.001, 0.01])


@settings(max_examples=80, deadline=None)
@given(arrays(np.float64, (5, 4), elements=st.floats(-1e4, 1e4, allow_nan=False, allow_infinity=False)))
def test_quantize_matches_reference_and_round_trips(states):
    q = quantize(states, RES)
    np.testing.assert_array_equal(q, quantize_reference(states, RES))
    back = dequantize(q, RES)
    assert np.all(np.abs(back - states) <= RES / 2 + 1e-9 * np.maximum(1, np.abs(states)))
    # idempotent on the grid
    np.testing.assert_array_equal(quantize(back, RES), q)


def test_round_half_up():
    q = quantize(np.array([[0.005, -0.005, 0.0015, 0.0249]]), RES)
    assert q.tolist() == [[1, 0, 2, 2]]
