"""The paper's figures (examples/paper/paper_figures.py): scripts run end to end, and the
numbers behind them checked against computations that do not share their code path.
"""
import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

import bowsynth
from bowsynth import theory as T
from bowsynth.reference import waveguide_sampled

_PATH = Path(__file__).resolve().parents[1] / "examples" / "paper" / "paper_figures.py"
_spec = importlib.util.spec_from_file_location("paper_figures", _PATH)
P = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(P)

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _png_ok(path):
    data = Path(path).read_bytes()
    return data[:8] == PNG_MAGIC and len(data) > 10_000


@pytest.mark.parametrize("name", ["scGammaPlot", "NLS-roots", "Trivial-Fil-Phase", "Trivial-FullSim"])
def test_figure_script_writes_png(tmp_path, name):
    report = P.main(["--figure", name, "--out", str(tmp_path)])
    png = tmp_path / f"{name}.png"
    assert png.exists() and _png_ok(png)
    assert report[name]["png"] == str(png)


def test_printed_gamma_agrees_except_for_rounding(tmp_path):
    res = P.fig_gamma(str(tmp_path))
    # algebraically right: equal to rounding on [-1, 1] ...
    assert max(res["max_rel_diff_printed_on_[-1,1]"].values()) < 1e-12
    # ... but the cancellation costs digits at small lambda mu (0.06 % at Gamma = 1)
    assert res["rel_diff_printed_at_lam_1e-12"][1.0] > 1e-5


def test_a0_eigenvalues_are_the_normal_modes():
    """eig of the truncated A0 matrix = {0, 0} and -pi k beta +- i pi k sqrt(c^2 - beta^2), k >= 2."""
    y1, lam, G, N = 1.0, 1.0, 20.0, 30
    ev = np.linalg.eigvals(P.a0_matrix(y1, lam, N, Gamma=G))
    c2 = T.c2(y1, lam, mu=1.0, Gamma=G, xi=P.XI)
    assert np.sum(np.abs(ev) < 1e-9) == 2
    k = np.arange(2, N + 1)
    want = np.concatenate([-np.pi * k * P.BETA + 1j * np.pi * k * math.sqrt(c2 - P.BETA ** 2),
                           -np.pi * k * P.BETA - 1j * np.pi * k * math.sqrt(c2 - P.BETA ** 2)])
    got = ev[np.abs(ev) > 1e-9]
    assert got.size == want.size
    for w in want:
        assert np.min(np.abs(got - w)) < 1e-9 * abs(w)


@pytest.mark.parametrize("Gamma", [20.0, 0.0])
def test_layer_pencil_converges_to_roots_of_delta(Gamma):
    """Finite eigenvalues of the N-mode layer problem -> roots of Delta (theory.char_function) like 1/N."""
    y1, lam = 1.0, 1.0
    pen = P.layer_pencil_roots(y1, lam, 160, Gamma=Gamma)
    lim = 6.5 * np.pi * math.sqrt(T.c2(y1, lam, mu=1.0, Gamma=Gamma, xi=P.XI))
    roots, resid = P.refine_delta_roots(pen[np.abs(pen) < lim], y1, lam, Gamma=Gamma)
    assert roots.size >= 8 and np.max(resid) < 1e-12
    cplx = [r for r in roots if abs(r) > 1.0]
    near = {}
    for N in (20, 40, 80):
        pN = P.layer_pencil_roots(y1, lam, N, Gamma=Gamma)
        near[N] = np.array([pN[np.argmin(np.abs(pN - r))] for r in cplx])
    errs = [np.max(np.abs(near[N] - cplx) / np.abs(cplx)) for N in (20, 40, 80)]
    assert errs[2] < 5e-3
    assert 1.8 < errs[0] / errs[1] < 2.2 and 1.8 < errs[1] / errs[2] < 2.2     # first order in 1/N
    richardson = 2 * near[80] - near[40]
    assert np.max(np.abs(richardson - cplx) / np.abs(cplx)) < 0.1 * errs[2]
    real = roots[np.abs(roots.imag) < 1e-9]
    if Gamma == 0.0:
        assert np.min(np.abs(real)) < 1e-12                                   # the root stays at 0
    else:
        assert np.min(np.abs(real - T.rightmost_root(y1, lam, mu=1.0, Gamma=Gamma, beta=P.BETA, xi=P.XI))) < 1e-12


@pytest.mark.parametrize("y1,lam", [(0.3, 1.0), (-0.5, 0.5), (0.05, -1.0)])
def test_rightmost_root_against_direct_sum(y1, lam):
    """theory.rightmost_root (fig. NLS-charRoot) against Brent on Delta summed directly to k = 2e5."""
    direct = P.rightmost_bruteforce(y1, lam, Gamma=10.0)
    assert direct == pytest.approx(T.rightmost_root(y1, lam, mu=1.0, Gamma=10.0, beta=P.BETA, xi=P.XI),
                                   rel=1e-8)
    # same sign as -sigma d- (proposition Conc-Hyperbolicity vs theorem Normal-hyperbolicity)
    assert np.sign(direct) == np.sign(T.d_minus(y1, lam, mu=1.0, Gamma=10.0, beta=P.BETA, xi=P.XI))


def test_fast_formulas_match_theory():
    for G in (0.0, 10.0, 20.0):
        assert P.check_fast_formulas(P.NLS(Gamma=G)) < 1e-12


def test_rom_trajectory_matches_engine():
    """The figure's hybrid ROM (solve_ivp, ybar coordinates) against bowsynth.simulate("rom")."""
    nls = P.NLS(Gamma=20.0)
    z0, m0 = P.rest_start(nls, 0.2)
    assert m0 == 0 and 0 < z0[3] < 1
    t, _, m = P.rom_trajectory(nls, 0.2, 1.0, z0, m0, 1.5)
    release = P._stick_intervals(t, m)[0][1]
    r = bowsynth.simulate("rom", dict(mu=1.0, v0=0.2, xi=P.XI, beta=P.BETA, Gamma=20.0, friction="coulomb"),
                          1.5, dt=1e-3, outputs=["friction"])
    assert r.events["kind"][0] == "slip"
    assert release == pytest.approx(r.events["time"][0], abs=1e-7)
    # the jump at t = 0: lambda0 with int_0^lambda0 d± = v0, the engine's first sample
    assert r.signals["friction"][0] == pytest.approx(z0[3], rel=1e-9)


def test_section2_rom_corrected_is_exact_printed_is_not():
    """Fig. Trivial FullSim: the script's section-2 ROM equals the exact string (waveguide_sampled);
    as printed (kappa sign, index ranges of eq. Trivial BetaFin) it does not."""
    v0, xi, dt, dur = P.V0_LIN, P.XI_LIN, 1e-3, 8.0
    ref = waveguide_sampled(1.0, v0, xi, "coulomb", duration=dur - dt, dt=dt).signals["friction"]
    _, lam, _, _ = P.section2_rom(v0, xi, dur, dt)
    n = min(lam.size, ref.size)
    assert np.max(np.abs(lam[:n] - ref[:n])) < 1e-12
    _, lam_p, _, _ = P.section2_rom(v0, xi, dur, dt, printed=True)
    assert np.max(np.abs(lam_p[:n] - ref[:n])) > 1.0


def test_linear_full_model_orbit_and_skeleton():
    """Section 2: the exact string ends on a slip orbit of eq. Trivial 1DOF around y* (lambda = 1)
    of radius 2.9 % above the skeleton's tangent orbit v0/pi."""
    v0 = P.V0_LIN
    d = P.full_linear(v0, P.XI_LIN, 12.0)
    sel = d["t"] > 4.0
    assert np.all(d["lam"][sel] == 1.0)
    r = np.hypot(d["y"][sel] - d["y_star"], d["yd"][sel] / np.pi)
    assert np.ptp(r) < 1e-9
    assert r.mean() / (v0 / np.pi) == pytest.approx(1.0288, abs=5e-4)
    # the skeleton from rest: slip, stick at lambda = y/y*, then the tangent orbit (radius v0/pi)
    pieces = P.skeleton_linear(0.0, 0.0, 1.0, 6.0, v0=v0)
    kinds = [p[0] for p in pieces]
    assert kinds[:3] == ["slip", "jump", "stick"]
    last = pieces[-1]
    rr = np.hypot(last[2] - d["y_star"], last[3] / np.pi)
    assert np.allclose(rr, v0 / np.pi, rtol=1e-9)
