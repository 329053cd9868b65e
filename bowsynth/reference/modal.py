r"""Full-string modal reference solver of eq. ``StringPDEDamp`` with the exact discrete contact.

Model
-----
String on ``[0, 1]`` (bridge at ``x = 0``, nut at ``x = 1``), displacement
``u = sum_k q_k sin(k pi x)``, ``k = 1 .. N``. Eq. ``StringPDEDamp`` with the
contact force ``F = mu lambda`` at ``x = xi`` (eq. ``NLS-innerBC``:
``T [u_x(xi-) - u_x(xi+)] = mu lambda``) reads, mode by mode
(``D sin(k pi x) = k pi sin(k pi x)``, ``int_0^1 sin^2 = 1/2``),

.. math::

    \ddot q_k + 2\beta\omega_k\dot q_k + T\omega_k^2 q_k = 2\mu\lambda s_k,
    \qquad \omega_k = k\pi,\quad s_k = \sin k\pi\xi,

    T = 1 + \frac{\Gamma}{2}\int_0^1 u_x^2\,dx = 1 + \frac{\Gamma}{4}\sum_k \omega_k^2 q_k^2
    \quad\text{(Kirchhoff-Carrier)}.

Outputs: contact velocity ``v = u_t(xi) = sum_k s_k qdot_k``, relative
velocity ``h = v0 - v``, bridge force ``T u_x(0, t) = T sum_k omega_k q_k``.

Time stepping
-------------
Fixed step ``dt``. Over each step ``lambda`` is held constant and every mode
is propagated *exactly* (damped oscillator with a constant force:
``alpha_k = beta omega_k``, ``Omega_k = omega_k sqrt(T - beta^2)``). With
``Gamma > 0`` the tension is frozen over the step at a midpoint value
``T(q(t_n + dt/2))`` predicted by an exact half step with the tension at
``t_n`` and the previous ``lambda`` (second order in ``dt``). The contact is
resolved *exactly for the discrete system*: the contact velocity at the end
of the step is linear in the step's ``lambda``,

.. math::

    v_{n+1} = v_\mathrm{free} + G\lambda,\qquad
    G = \sum_k s_k \cdot 2\mu s_k\, e^{-\alpha_k dt}\,\frac{\sin\Omega_k dt}{\Omega_k} > 0,

(``v_free``: end-of-step contact velocity with ``lambda = 0``), so each step is
the load-line problem ``h = w - G lambda``, ``w = v0(t_{n+1}) - v_free``,
solved with :func:`bowsynth.friction.resolve_contact` (McIntyre-Woodhouse
rule, starting in stick). This is a backward-Euler-like (first order)
treatment of the contact; the contact law then holds exactly at every step
end. ``G`` tends to ``mu / 2`` (the continuous string's gap) only when
``N dt >> 1``; for ``N dt < 1`` the truncated string responds, over one step,
like a point mass and ``G < mu / 2`` (e.g. ``G = 0.247 mu`` for ``N = 400``,
``dt = 1/2000``, ``xi = 0.2``): the rest of the gap builds up over the
following steps through ``v_free``.

Branch changes are events; their times are interpolated inside the step by
linear interpolation of ``w`` to the boundary of the branch that ceased
(``|w| = G`` for stick, ``w = g_min`` at a fold, ``|w| = G`` otherwise).

Implementation: with ``Gamma = 0`` the modes are advanced as complex
amplitudes ``z_k = qdot_k + (alpha_k + i Omega_k) q_k``
(``z' = (-alpha + i Omega) z + f``, one complex multiply per mode and step, in
numpy); with ``Gamma > 0`` the propagator changes every step and two small
numba kernels (``@njit(cache=CACHE)``, no fastmath) do the per-mode work. The
contact is always solved by :func:`bowsynth.friction.resolve_contact`.

Convergence to the continuous string: refine ``N`` and ``dt`` together
(``N dt`` fixed keeps ``G`` fixed); errors are then ``O(1/N)`` in the mean
(corners are smeared over ``~1/N`` with Gibbs' 9 % overshoot). Refining
``dt`` alone at fixed ``N`` converges to the ``N``-mode system, not to the
string.
"""

from __future__ import annotations

import math
from numbers import Integral, Real

import numba
import numpy as np

from bowsynth._jit import CACHE
from bowsynth.errors import ParameterError
from bowsynth.friction import friction_law, resolve_contact
from bowsynth.reference.waveguide import (
    Event,
    Result,
    _positive,
    _sample_pc,
    _unit_open,
    _v0_schedule,
    event_kind,
)

__all__ = ["modal_string", "modal_gap"]


def _modes(n_modes, xi):
    k = np.arange(1, n_modes + 1, dtype=float)
    om = k * np.pi
    s = np.sin(om * xi)
    return om, s


def _propagators(om, beta, T, dt):
    """Exact one-step propagator of ``q'' + 2 a q' + T om^2 q = f`` (``a = beta om``).

    Returns ``a11, a12, a21, a22`` (free part) and ``cq, cp`` (response of
    ``q`` and ``q'`` to a unit constant force from rest).
    """
    al = beta * om
    Om = om * math.sqrt(T - beta * beta)
    E = np.exp(-al * dt)
    C = np.cos(Om * dt)
    S = np.sin(Om * dt)
    SO = S / Om
    a11 = E * (C + al * SO)
    a12 = E * SO
    a21 = -E * (T * om * om) * SO
    a22 = E * (C - al * SO)
    # 1 - E (C + al S / Om) without the worst cancellation
    one_minus = -np.expm1(-al * dt) + E * (2.0 * np.sin(0.5 * Om * dt) ** 2 - al * SO)
    cq = one_minus / (T * om * om)
    cp = E * SO
    return a11, a12, a21, a22, cq, cp


@numba.njit(cache=CACHE)
def _kc_free_step(q, p, lam_prev, om, s, f, beta, Gamma, dt, qf, pf, bq, bp):
    """One step of the Kirchhoff-Carrier string with ``lambda = 0`` plus the unit-``lambda`` response.

    The tension is frozen at ``T(q(t_n + dt/2))``, ``q(t_n + dt/2)`` predicted
    by an exact half step with ``T(t_n)`` and ``lam_prev``. Fills ``qf, pf``
    (free end-of-step state) and ``bq, bp`` (response to ``lambda = 1``);
    returns ``(v_free, G, T_mid)``.
    """
    n = q.size
    acc = 0.0
    for k in range(n):
        acc += om[k] * om[k] * q[k] * q[k]
    Tn = 1.0 + 0.25 * Gamma * acc
    sq = math.sqrt(Tn - beta * beta)
    hdt = 0.5 * dt
    acc = 0.0
    for k in range(n):
        al = beta * om[k]
        Om = om[k] * sq
        Eh = math.exp(-al * hdt)
        Sh = math.sin(Om * hdt)
        SOh = Sh / Om
        qh = Eh * (q[k] * math.cos(Om * hdt) + (p[k] + al * q[k]) * SOh)
        if lam_prev != 0.0:
            sh2 = math.sin(0.5 * Om * hdt)
            one_minus = -math.expm1(-al * hdt) + Eh * (2.0 * sh2 * sh2 - al * SOh)
            qh += lam_prev * f[k] * one_minus / (Tn * om[k] * om[k])
        acc += om[k] * om[k] * qh * qh
    Tm = 1.0 + 0.25 * Gamma * acc
    sq = math.sqrt(Tm - beta * beta)
    vfree = 0.0
    G = 0.0
    for k in range(n):
        al = beta * om[k]
        Om = om[k] * sq
        E = math.exp(-al * dt)
        C = math.cos(Om * dt)
        S = math.sin(Om * dt)
        SO = S / Om
        K2 = Tm * om[k] * om[k]
        qf[k] = E * ((C + al * SO) * q[k] + SO * p[k])
        pf[k] = E * (-K2 * SO * q[k] + (C - al * SO) * p[k])
        s2 = math.sin(0.5 * Om * dt)
        one_minus = -math.expm1(-al * dt) + E * (2.0 * s2 * s2 - al * SO)
        bq[k] = f[k] * one_minus / K2
        bp[k] = f[k] * E * SO
        vfree += s[k] * pf[k]
        G += s[k] * bp[k]
    return vfree, G, Tm


@numba.njit(cache=CACHE)
def _kc_update(q, p, qf, pf, bq, bp, lam, om, Gamma):
    """``q = qf + lam bq``, ``p = pf + lam bp`` in place; returns ``(T, T u_x(0))``."""
    acc = 0.0
    br = 0.0
    for k in range(q.size):
        q[k] = qf[k] + lam * bq[k]
        p[k] = pf[k] + lam * bp[k]
        acc += om[k] * om[k] * q[k] * q[k]
        br += om[k] * q[k]
    T = 1.0 + 0.25 * Gamma * acc
    return T, T * br


def modal_gap(mu, xi, *, beta=0.0, T=1.0, n_modes=400, dt=1.0 / 2000):
    """Discrete load-line gap ``G`` of the modal string (module docstring).

    Parameters
    ----------
    mu, xi, beta, n_modes, dt
        As for :func:`modal_string`.
    T : float
        Tension (1 at rest).

    Returns
    -------
    float
        ``G = sum_k 2 mu s_k^2 exp(-beta omega_k dt) sin(Omega_k dt) / Omega_k``.
    """
    om, s = _modes(int(n_modes), float(xi))
    cp = _propagators(om, float(beta), float(T), float(dt))[5]
    return float(2.0 * mu * np.dot(s * s, cp))


def modal_string(mu, v0, xi, *, beta=0.0, Gamma=0.0, friction="coulomb", n_modes=400, dt=1.0 / 2000,
                 duration=4.0, output_every=1, q0=None, p0=None):
    """Bowed string of eq. ``StringPDEDamp`` with ``N`` modes and the exact discrete contact.

    Parameters
    ----------
    mu : float
        Friction limit ``>= 0`` (``0``: bow lifted, free string).
    v0 : float or sequence of (time, v0)
        Signed bow velocity; a number is constant from ``t = 0``, a list of
        breakpoints is piecewise constant (``0`` before the first); the step
        ending at ``t_{n+1}`` uses ``v0(t_{n+1})``.
    xi : float
        Bow position in ``(0, 1)`` measured from the bridge (``x = 0``).
    beta : float
        Damping ratio of every mode, ``0 <= beta < 1``.
    Gamma : float
        Kirchhoff-Carrier stiffness ``>= 0`` (``T = 1 + Gamma/2 int u_x^2``).
    friction : spec
        Friction law (see :func:`bowsynth.friction.friction_law`).
    n_modes : int
        Number of modes ``N >= 1``.
    dt : float
        Time step ``> 0``.
    duration : float
        End time; ``round(duration / dt)`` steps are taken.
    output_every : int
        Output every ``m``-th step (and ``t = 0``).
    q0, p0 : array_like [shape=(n_modes,)], optional
        Initial modal displacements and velocities (default: rest).

    Returns
    -------
    Result
        ``t``; ``signals``: ``contact_velocity``, ``friction`` (the
        ``lambda`` held over the step that ends at each sample; at ``t = 0``
        that of the first step), ``relative_velocity``, ``bridge_force``,
        ``tension``; ``events`` (branch changes, times interpolated inside
        the step); ``params`` (inputs, plus ``gap``: ``G`` of the last step);
        ``final_state``: ``(q, qdot)`` modal amplitudes at the end.

    Notes
    -----
    Cost is ``O(N)`` work plus one scalar contact solve per step: with
    ``N = 400``, ``dt = 1/2000`` about 15 us per step for ``Gamma = 0`` (a
    2-period run, 8000 steps, takes ~0.15 s) and ~60 us per step for
    ``Gamma > 0`` (the per-step propagator needs ~5 N transcendental
    functions).
    """
    mu = _positive("mu", mu, allow_zero=True)
    xi = _unit_open("xi", xi)
    if isinstance(beta, bool) or not isinstance(beta, Real) or not (0.0 <= float(beta) < 1.0):
        raise ParameterError(f"beta must be a number in [0, 1), got {beta!r}")
    beta = float(beta)
    Gamma = _positive("Gamma", Gamma, allow_zero=True)
    if isinstance(n_modes, bool) or not isinstance(n_modes, Integral) or n_modes < 1:
        raise ParameterError(f"n_modes must be an integer >= 1, got {n_modes!r}")
    n_modes = int(n_modes)
    dt = _positive("dt", dt)
    duration = _positive("duration", duration)
    if isinstance(output_every, bool) or not isinstance(output_every, Integral) or output_every < 1:
        raise ParameterError(f"output_every must be an integer >= 1, got {output_every!r}")
    law = friction_law(friction)
    vt, vv = _v0_schedule(v0)
    n_steps = int(round(duration / dt))
    if n_steps < 1:
        raise ParameterError(f"duration must be >= dt, got duration={duration!r}, dt={dt!r}")

    om, s = _modes(n_modes, xi)
    f = 2.0 * mu * s  # modal force per unit lambda
    q = np.zeros(n_modes) if q0 is None else np.array(q0, dtype=float)
    p = np.zeros(n_modes) if p0 is None else np.array(p0, dtype=float)
    if q.shape != (n_modes,) or p.shape != (n_modes,) or not (np.all(np.isfinite(q)) and np.all(np.isfinite(p))):
        raise ParameterError(f"q0 and p0 must be finite arrays of shape ({n_modes},)")
    om2 = om * om
    bridge_w = om  # u_x(0) = sum om_k q_k

    def tension(qq):
        return 1.0 + 0.25 * Gamma * float(np.dot(om2, qq * qq))

    t_steps = np.arange(1, n_steps + 1) * dt
    v0_end = _sample_pc(vt, vv, t_steps, 1e-12)
    v0_start = float(_sample_pc(vt, vv, 0.0, 1e-12))

    n_out = n_steps // output_every + 1
    out_t = np.zeros(n_out)
    out_v = np.zeros(n_out)
    out_lam = np.zeros(n_out)
    out_h = np.zeros(n_out)
    out_bridge = np.zeros(n_out)
    out_T = np.zeros(n_out)
    T = tension(q)
    out_v[0] = float(np.dot(s, p))
    out_h[0] = v0_start - out_v[0]
    out_bridge[0] = T * float(np.dot(bridge_w, q))
    out_T[0] = T

    lam = 0.0
    branch = "stick"
    events = []
    w_prev = None
    fold_cache = {}
    j = 1

    def event_time(t0, w, G):
        """Time of the branch change inside ``[t0, t0 + dt]`` by linear interpolation of ``w``."""
        if w_prev is None or w == w_prev:
            return t0 + dt
        if branch == "stick":
            wb = G if w > 0 else -G
        else:
            if G not in fold_cache:
                fold_cache.clear()
                fold_cache[G] = law.fold(G)
            fo = fold_cache[G]
            wb = fo[1] if fo is not None else G
            if branch == "slip-":
                wb = -wb
        frac = (wb - w_prev) / (w - w_prev)
        return t0 + min(1.0, max(0.0, frac)) * dt

    def contact(n, v0n, vfree, G):
        """Resolve the step's contact on the discrete load line; returns (h, v)."""
        nonlocal lam, branch, w_prev
        if mu <= 0.0:
            return v0n - vfree, vfree
        w = v0n - vfree
        h, lam_new, new_branch, _ = resolve_contact(w, G, law, branch)
        if new_branch != branch:
            events.append(Event(event_time(n * dt, w, G), event_kind(branch, new_branch), lam, lam_new))
        branch, lam = new_branch, lam_new
        w_prev = w
        return h, vfree + G * lam

    def record(n, v, h, bridge, T):
        """Store the outputs at the end of step n; stop on a non-finite state."""
        nonlocal j
        out_t[j] = (n + 1) * dt
        out_v[j] = v
        out_lam[j] = lam
        out_h[j] = h
        out_bridge[j] = bridge
        out_T[j] = T
        j += 1
        if not (math.isfinite(v) and math.isfinite(lam)):
            raise ParameterError(f"modal_string became non-finite at t = {(n + 1) * dt:.6g}; reduce dt")

    if Gamma == 0.0:
        # complex modal amplitudes z = qdot + (alpha + i Omega) q obey z' = (-alpha + i Omega) z + f
        al = beta * om
        Om = om * math.sqrt(1.0 - beta * beta)
        c = np.exp(1j * Om * dt)
        em1 = np.expm1(-al * dt) * c + (-2.0 * np.sin(0.5 * Om * dt) ** 2 + 1j * np.sin(Om * dt))
        E = np.exp(-al * dt) * c  # e^{mu dt}
        bz = f * em1 / (-al + 1j * Om)  # response to a unit lambda held over the step
        cw = np.empty(2 * n_modes)  # v = sum s (Re z - alpha/Omega Im z)
        cw[0::2] = s
        cw[1::2] = -s * al / Om
        bw = np.zeros(2 * n_modes)  # u_x(0) = sum om/Omega Im z
        bw[1::2] = om / Om
        z = p + (al + 1j * Om) * q
        zf = np.empty_like(z)
        tmp = np.empty_like(z)
        zv = z.view(float)
        zfv = zf.view(float)
        G = float(np.dot(cw, bz.view(float)))
        for n in range(n_steps):
            np.multiply(E, z, out=zf)
            vfree = float(np.dot(cw, zfv))
            h, v = contact(n, float(v0_end[n]), vfree, G)
            np.multiply(bz, lam, out=tmp)
            np.add(zf, tmp, out=z)
            if n == 0:
                out_lam[0] = lam
            if (n + 1) % output_every == 0:
                record(n, v, h, float(np.dot(bw, zv)), 1.0)
        q = z.imag / Om
        p = z.real - al * q
    else:
        qf, pf, bq, bp = (np.empty(n_modes) for _ in range(4))
        for n in range(n_steps):
            vfree, G, _ = _kc_free_step(q, p, lam, om, s, f, beta, Gamma, dt, qf, pf, bq, bp)
            h, v = contact(n, float(v0_end[n]), vfree, G)
            T_out, bridge = _kc_update(q, p, qf, pf, bq, bp, lam, om, Gamma)
            if n == 0:
                out_lam[0] = lam
            if (n + 1) % output_every == 0:
                record(n, v, h, bridge, T_out)
    sig = {
        "contact_velocity": out_v,
        "friction": out_lam,
        "relative_velocity": out_h,
        "bridge_force": out_bridge,
        "tension": out_T,
    }
    params = {"model": "modal_string", "mu": mu, "v0": v0, "xi": xi, "beta": beta, "Gamma": Gamma,
              "friction": law.spec, "n_modes": n_modes, "dt": dt, "duration": n_steps * dt,
              "output_every": int(output_every), "gap": G}
    res = Result(out_t, sig, events, params)
    res.final_state = (np.array(q), np.array(p))
    return res
