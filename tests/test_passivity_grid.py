"""The fast passivity check (passive_on_grid) against the direct sum line_gain."""
import math

import numpy as np
import pytest

from bowsynth import _kernels as K


def _fitted(beta, xi, dt):
    om = math.sqrt(1 - beta * beta)
    db, dn, do = K.exact_delays(xi, dt)
    mmax = max(64, int(math.ceil(K.T_CORE * om * dn / 2.0)) + 3)
    taps = np.zeros((K.T_ROWS, 2 * mmax + 1))
    xi_ = np.zeros(K.XI_LEN, dtype=np.int64)
    work = np.zeros(K.W_SHAPE)
    K.loss_filters(beta, om, dt, db, dn, do, mmax, taps, xi_, work)
    return taps, xi_, work


def _grid(taps, q, m, nbox):
    """kernel_is_passive's two uniform grids: (th0, h, npts) each."""
    rlo = taps[K.T_BOXR + 2 * q, 0] + 0.5
    rhi = taps[K.T_BOXR + 2 * q, nbox - 1] + 0.5
    th_hi = min(math.pi, 8 * math.pi / rlo)
    n1 = min(8192, int(math.ceil(16 * rhi * th_hi / math.pi)) + 8)
    n2 = min(8192, 16 * (m + 1) + 8)
    return (0.0, th_hi / n1, n1), (th_hi, (math.pi - th_hi) / n2, n2)


@pytest.mark.parametrize("beta,xi,f0", [(0.01, 0.2, 220), (0.005, 0.125, 110), (0.03, 0.13, 440),
                                         (0.003, 0.3, 220), (0.1, 0.08, 660)])
def test_fast_grid_agrees_with_the_direct_sum(beta, xi, f0):
    """Scaled so that the direct sum's grid maximum is 1 + 1e-9 -+ 1e-11, the fast
    evaluation must decide the same way: its error is below 1e-11."""
    taps, xi_, work = _fitted(beta, xi, 2 * f0 / 96000)
    checked = 0
    for q in (0, 1):
        m, nbox = int(xi_[K.XI_MB + q]), int(xi_[K.XI_NBOXB + q])
        if nbox == 0:
            continue
        for th0, h, n in _grid(taps, q, m, nbox):
            gmax = max(abs(K.line_gain(taps, q, m, nbox, th0 + i * h)) for i in range(1, n + 1))
            for target, expect in ((1 + 1e-9 - 1e-11, True), (1 + 1e-9 + 1e-11, False)):
                t = taps.copy()
                t[q] *= target / gmax
                t[K.T_BOXH + 2 * q] *= target / gmax
                assert K.passive_on_grid(t, q, m, nbox, th0, h, n, work) == expect
                checked += 1
    assert checked >= 4
