"""micromacro._jit: Numba compilation with the SLP vectoriser on, for one function only."""

import threading

import numba
import numpy as np

from micromacro import _jit


@_jit.njit(fastmath={"reassoc", "contract"})
def _block_products(a, x, out):  # pragma: no cover - compiled
    for p in range(a.shape[0]):
        for i in range(6):
            for q in range(6):
                s = 0.0
                for k in range(6):
                    s += a[p, i, k] * x[p, k, q]
                out[p, i, q] = s
    return out


def test_result_equals_numpy_and_the_switch_is_restored():
    before = numba.config.SLP_VECTORIZE
    rng = np.random.default_rng(0)
    a, x = rng.standard_normal((2, 40, 6, 6))
    out = _block_products(a, x, np.empty_like(a))
    np.testing.assert_allclose(out, a @ x, rtol=1e-13, atol=1e-13)
    assert numba.config.SLP_VECTORIZE == before  # only while compiling
    f32 = _block_products(a.astype(np.float32), x.astype(np.float32), np.empty_like(a, np.float32))
    np.testing.assert_allclose(f32, a @ x, rtol=1e-4, atol=1e-4)  # a second signature
    assert len(_block_products.dispatcher.overloads) == 2


def test_first_calls_from_two_threads():
    """Two threads compiling at once: the lock serialises them; both get the result."""
    before = numba.config.SLP_VECTORIZE

    @_jit.njit()
    def twice(v):  # pragma: no cover - compiled
        return 2.0 * v

    results = []
    threads = [threading.Thread(target=lambda: results.append(twice(1.5))) for _ in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert results == [3.0, 3.0]
    assert numba.config.SLP_VECTORIZE == before
