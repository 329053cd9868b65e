"""The bow's admittance of the damped string against the delay loop, for three wave speeds.

The modal string (roots -beta k pi +- i k pi w', w' = sqrt(1 - beta^2); the string of
``bowsynth.reference.modal_string``) has at the bow point xi the admittance

    Y(w) = sum_k 2 sin^2(k pi xi) i w / (k^2 pi^2 - w^2 + 2 i beta k pi w),

an independent closed form (the modal sum, 20000 modes).  A delay model with a zero-phase
Poisson loss on each path (bridge side 2 xi, nut side 2 (1 - xi)) has

    Y(w) = (1 + R_b)(1 + R_n) / (2 (1 - R_b R_n)),  R = -exp(-a |w| - i w D),

a = beta L / w' for a path of length L and D = L / speed.  For each speed (w': the free
modes' phase speed; 1: the undamped speed, what ``_kernels.exact_delays`` uses; 1 / w': a
wave of real frequency) the script prints the largest |Y - Y_modal| relative to the peak of
|Y_modal| over 0.3 < w < 30 and the shift of the conductance peaks (max of Re Y) near the
harmonics in cents.  The loop's poles are analytic: 2 pi k / (D + a^2 / D) - i a w / D, so
with D = 2 w' and a = 2 beta they are the string's roots.  This is a check of the linear
theory with ideal kernels (docs/engine.md, "The delays at O(beta^2)"); the engine's bowed
pitch against the modal string is benchmarks/exact_grid.py.

Usage: python3 benchmarks/admittance.py
"""
import numpy as np
from scipy.optimize import minimize_scalar

K_MODES = 20000


def y_modal(w, xi, beta):
    k = np.arange(1, K_MODES + 1)[:, None]
    wk = k * np.pi
    return np.sum(2 * np.sin(wk * xi) ** 2 * 1j * w / (wk ** 2 - w ** 2 + 2j * beta * wk * w), axis=0)


def y_delay(w, xi, beta, speed):
    om = np.sqrt(1 - beta ** 2)
    out = 1.0 + 0j
    rr = 1.0 + 0j
    for L in (2 * xi, 2 * (1 - xi)):
        R = -np.exp(-beta * L / om * np.abs(w) - 1j * w * L / speed)
        out = out * (1 + R)
        rr = rr * R
    return out / (2 * (1 - rr))


def peak(f, n):
    r = minimize_scalar(lambda x: -f(np.array([x]))[0].real, bounds=(n * np.pi * 0.98, n * np.pi * 1.02),
                        method="bounded", options={"xatol": 1e-12})
    return r.x


def main():
    ws = np.linspace(0.3, 30.0, 3001) + 1e-4
    print("beta   xi    speed        max|Y - Ymodal|/peak   peak shift (cents) at k = 1, 3, 5")
    for beta in (0.01, 0.03, 0.1):
        om = np.sqrt(1 - beta ** 2)
        for xi in (0.13, 0.3):
            ym = y_modal(ws, xi, beta)
            for name, c in (("w'", om), ("1", 1.0), ("1/w'", 1 / om)):
                yd = y_delay(ws, xi, beta, c)
                err = np.max(np.abs(yd - ym)) / np.max(np.abs(ym))
                sh = [1200 * np.log2(peak(lambda x: y_delay(x, xi, beta, c), n) /
                                     peak(lambda x: y_modal(x, xi, beta), n)) for n in (1, 3, 5)]
                print(f"{beta:<6g} {xi:<5g} {name:<12s} {err:10.2e}             "
                      + "  ".join(f"{s:+.3f}" for s in sh))


if __name__ == "__main__":
    main()
