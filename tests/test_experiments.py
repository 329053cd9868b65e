"""bowsynth.experiments: the Helmholtz start, Schelleng's limits, the sweeps, CSV + resume,
the local process pool and a Dask LocalCluster, and the CLI."""
import csv
import io
import json
import math
from pathlib import Path

import numpy as np
import pytest

from bowsynth import _kernels as K
from bowsynth import cli
from bowsynth.analysis import analyze, analyze_arrays
from bowsynth.experiments import (Config, Sweep, _Run, guettler_label, helmholtz_modal_state, hysteresis_loop,
                                  run_point, run_sweep, schelleng_limits, write_helmholtz_exact)
from bowsynth.friction import friction_law
from bowsynth.presets import load_preset
from bowsynth.reference import modal_string

HYP = {"law": "hyperbolic", "ratio": 0.5, "vc": 0.05}
DT = 2 * 220 / 48000


@pytest.mark.parametrize("xi", [0.1, 0.2, 0.37])
def test_written_helmholtz_state_repeats_exactly_when_lossless(xi):
    """The ideal Helmholtz motion written into the exact model's delay lines: lossless, it
    releases every 2 with stick fraction 1 - xi from the first release on (t = 1 - xi: the
    state is written mid-stick), to rounding off the sample grid too (2e-15 measured): the
    written state records its jumps, the bow passes each on
    where it arrives (at a step's start too) and records the outgoing ones.  The only jumps
    of that motion are the corner's, of size v0 / xi: every jump the lines hold is one (a
    lossless line's cell-boundary differences, read as jumps, made thousands of small ones)."""
    p = dict(mu=0.8, v0=0.1, xi=xi, beta=0.0, Gamma=0.0, friction=HYP)
    run = _Run("exact", p, DT)
    write_helmholtz_exact(run.voice, 0.8, 0.1, xi, HYP)
    run.advance(int(30 / DT))
    et, ek, tt, sg = run.arrays()
    rel = et[ek == "slip"]
    assert rel[0] == pytest.approx(1.0 - xi, abs=1e-9)
    assert np.max(np.abs(np.diff(rel) - 2.0)) < 1e-12
    assert abs(np.mean(np.diff(rel)) - 2.0) < 1e-13
    jumps = run.voice.buf[K.L_JX:K.L_JX + 2].ravel()
    jumps = jumps[jumps != 0.0]
    assert len(jumps) >= 2 and np.allclose(np.abs(jumps), 0.1 / xi, rtol=1e-9), jumps
    a = analyze_arrays(et, ek, tt, sg, p, window=20.0)
    assert a.regime == "helmholtz" and abs(a.cents) < 0.01
    assert a.stick_fraction == pytest.approx(1.0 - xi, abs=1e-4)
    # the string's velocity at the bow: v0 in stick, -v0 (1 - xi) / xi in slip
    cv = sg["contact_velocity"][tt > 20.0]
    assert np.median(cv[cv > 0]) == pytest.approx(0.1, abs=1e-9)
    assert np.median(cv[cv < 0]) == pytest.approx(-0.1 * (1 - xi) / xi, rel=1e-5)


def test_modal_helmholtz_state_matches_the_exact_one():
    """The same motion written into the 400-mode reference: releases every 2 and captures when
    the corner passes the bow, as in the exact model's written state (and stick fraction 1 - xi)."""
    q, p = helmholtz_modal_state(0.8, 0.1, 0.2, HYP, 400)
    r = modal_string(0.8, 0.1, 0.2, beta=0.0, friction=HYP, n_modes=400, dt=1 / 2000, duration=12.0,
                     q0=q, p0=p, output_every=4)
    a = analyze(r, window=10.0, debounce_tau=0.01, audio=False)
    assert a.regime == "helmholtz"
    assert abs(a.period - 2.0) < 2e-3
    assert a.stick_fraction == pytest.approx(0.8, abs=0.01)
    cap = [e.time for e in r.events if e.kind == "stick"]
    assert cap[0] == pytest.approx(0.3, abs=2e-3)       # corner at xi/2 going to the bridge: back at xi at 0.3


def test_schelleng_limits():
    law = friction_law(HYP)
    drop = 1.0 - float(law.phi(0.5))
    mx, mn = schelleng_limits(0.1, 0.2, 0.01, HYP)
    assert mx == pytest.approx(2 * 0.1 / (0.2 * drop))
    R = (1 + math.exp(-2 * math.pi * 0.01)) / (1 - math.exp(-2 * math.pi * 0.01))
    assert R == pytest.approx(1 / (math.pi * 0.01), rel=1e-3)
    assert mn == pytest.approx(0.1 / (2 * R * 0.04 * drop))
    # scaling: F_max ~ 1/xi, F_min ~ 1/xi^2 at a fixed slip friction (Coulomb-like vc -> 0 limit)
    f = {"law": "hyperbolic", "ratio": 0.5, "vc": 1e-9}
    a, b = schelleng_limits(0.1, 0.1, 0.01, f), schelleng_limits(0.1, 0.2, 0.01, f)
    assert a[0] / b[0] == pytest.approx(2.0) and a[1] / b[1] == pytest.approx(4.0)
    assert schelleng_limits(0.1, 0.2, 0.01, "coulomb") == (math.inf, math.inf)
    # in newtons for an instrument preset: Z0 = T0 / c, F = mu T0 / mu_s
    pre = load_preset("default")
    ph = pre.physical
    mu_s, mu_d = ph["friction"]["static"], ph["friction"]["dynamic"]
    v = 0.05
    mx, _ = schelleng_limits(v / pre.c, 0.1, pre.params["beta"], {"law": "hyperbolic", "ratio": mu_d / mu_s,
                                                                    "vc": 1e-12})
    assert mx / pre.mu_per_force == pytest.approx(2 * (pre.T0 / pre.c) * v / (0.1 * (mu_s - mu_d)))


def test_guettler_labels():
    P0 = 2.0
    ms = 1000.0 / 440.0          # 220 Hz: one time unit = 2.27 ms
    assert guettler_label(np.arange(0.0, 40.0, 2.0), P0, ms)[0] == "perfect"
    pre = [0.0, 1.0, 2.0, 3.0]                           # multiple slipping: 4 short intervals, 9.1 ms
    lab, th, prol, mult = guettler_label(np.r_[pre, 4.0 + np.arange(0, 40.0, 2.0)], P0, ms)
    assert lab == "acceptable" and mult == pytest.approx(4 * ms) and prol == 0.0
    assert th == pytest.approx(4.0 * ms)
    long_ = np.cumsum([0.0] + [3.0] * 40)                # prolonged periods throughout
    assert guettler_label(long_, P0, ms)[0] == "choked"
    assert guettler_label(np.arange(0.0, 80.0, 1.0), P0, ms)[0] == "multiple"
    assert guettler_label([1.0], P0, ms)[0] == "choked"
    assert guettler_label([1.0], P0, ms, sliding=True)[0] == "multiple"


def _flat_sweep(models=("exact",), steps=3):
    cfg = Config(kind="flattening", duration=80.0, window=20.0)
    return Sweep("flattening", cfg, [("mu", list(np.geomspace(0.3, 1.2, steps)))], {"xi": 0.2}, models)


def test_flattening_sweep_pool_csv_resume(tmp_path):
    out = tmp_path / "flat.csv"
    rows, summ = run_sweep(_flat_sweep(), str(out), jobs=2)
    got = list(csv.DictReader(open(out)))
    assert len(got) == 3 and {r["regime"] for r in got} == {"helmholtz"}
    cents = sorted(float(r["cents"]) for r in got)
    assert cents[0] < cents[-1]                          # flattening grows with force
    for col in ("mu", "period", "f0_hz", "cents", "stick_fraction", "slips_per_period", "regime", "model"):
        assert col in got[0]
    meta = json.loads(open(str(out) + ".json").read())
    assert meta["sweep"] == "flattening" and meta["friction"] == HYP and meta["software"].startswith("bowsynth")
    # interrupted after the first point: resume computes only the other two, results identical
    lines = open(out).read().splitlines()
    out.write_text("\n".join(lines[:2]) + "\n")
    log = io.StringIO()
    rows2, _ = run_sweep(_flat_sweep(), str(out), jobs=1, resume=True, progress=log)
    assert log.getvalue().count("\n") == 2
    again = {r["mu"]: r["cents"] for r in csv.DictReader(open(out))}
    assert len(again) == 3
    for r in got:
        assert float(again[r["mu"]]) == float(r["cents"])


def test_dask_local_cluster_gives_the_same_rows():
    distributed = pytest.importorskip("dask.distributed")
    sw = _flat_sweep(steps=2)
    ref = {round(r["mu"], 12): r["cents"] for r in run_sweep(sw, jobs=1)[0]}
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  dashboard_address=None) as cluster:
        rows, _ = run_sweep(sw, scheduler=cluster.scheduler_address)
    assert {round(r["mu"], 12): r["cents"] for r in rows} == ref


def test_hysteresis_loop():
    cfg = Config(kind="hysteresis", start="rest", hold=40.0, window=20.0)
    sw = Sweep("hysteresis", cfg, [("mu", list(np.geomspace(0.03, 1.5, 8)))])
    rows, summ = run_sweep(sw, jobs=1)
    assert [r["direction"] for r in rows].count("down") == 7
    loop = hysteresis_loop(rows, "mu")
    assert json.dumps(loop) == json.dumps(summ["exact"])
    # Helmholtz starts high going up and survives far lower going down (DESIGN.md 3: ~0.5 vs ~0.03)
    assert loop["threshold_up"] > 0.3 and loop["threshold_down"] < 0.1
    assert loop["width_ratio"] > 4 and loop["area_amplitude"] > 0


def test_compare_models_on_one_point():
    cfg = Config(kind="flattening", duration=30.0, window=16.0, n_modes=200, ref_dt=1 / 1000)
    rows = {m: run_point((Config(**{**cfg.__dict__, "model": m}), {"mu": 0.8})) for m in ("exact", "reference")}
    assert rows["exact"]["regime"] == rows["reference"]["regime"] == "helmholtz"
    assert abs(rows["exact"]["cents"] - rows["reference"]["cents"]) < 1.5


def test_cli_sweeps(tmp_path, capsys):
    m = tmp_path / "map.csv"
    assert cli.main(["sweep", "map", "--x", "xi:0.15:0.25:2", "--y", "mu:0.05:3:3:log", "--duration", "30",
                     "--window", "16", "--jobs", "1", "-q", "--out", str(m), "--plot", str(tmp_path / "m.png")]) == 0
    s = json.loads(capsys.readouterr().out)
    lim = s["summary"]["exact"]["limits"]
    assert [e["xi"] for e in lim] == [0.15, 0.25]
    assert all(e["schelleng_mu_max"] > e["schelleng_mu_min"] for e in lim)
    assert (tmp_path / "m.png").stat().st_size > 5000
    rows = list(csv.DictReader(open(m)))
    assert len(rows) == 6 and "xi" in rows[0] and "mu" in rows[0]
    a = tmp_path / "att.csv"
    assert cli.main(["sweep", "attack", "--preset", "default", "--x", "accel:2:8:2:log", "--y", "force:0.9:1.9:2",
                     "--attack-s", "0.1", "--jobs", "1", "-q", "--out", str(a)]) == 0
    capsys.readouterr()
    rows = list(csv.DictReader(open(a)))
    assert len(rows) == 4 and all(r["attack"] in ("perfect", "acceptable", "choked", "multiple", "raucous")
                                  for r in rows)
    assert "force_N" in rows[0] and "mu" in rows[0]        # physical and dimensionless
    assert float(rows[0]["mu"]) == pytest.approx(float(rows[0]["force_N"]) * load_preset("default").mu_per_force)


@pytest.mark.parametrize("argv,msg", [
    (["sweep", "flattening", "--param", "force", "--from", "0.1", "--to", "1"], "instrument preset"),
    (["sweep", "flattening", "--param", "nope", "--from", "0.1", "--to", "1"], "unknown parameter"),
    (["sweep", "map", "--x", "xi:0.1:0.2", "--y", "mu:0.1:1:3"], "NAME:FROM:TO:STEPS"),
    (["sweep", "flattening", "--param", "mu", "--from", "0.1", "--to", "1", "--friction", "coulomb",
      "--ratio", "0.5"], "coulomb"),
    (["sweep", "flattening", "--param", "mu", "--from", "-1", "--to", "1", "--log"], "--log"),
])
def test_cli_sweep_errors(tmp_path, capsys, argv, msg):
    assert cli.main(argv + ["--out", str(tmp_path / "x.csv"), "-q"]) == 2
    err = capsys.readouterr().err
    assert msg in err and err.count("\n") == 1


def test_cli_help_says_coulomb_gives_no_note(capsys):
    assert cli.main(["sweep", "--help"]) == 0
    assert "Coulomb friction" in capsys.readouterr().out


def test_cli_interrupt_keeps_finished_rows_and_resume_completes(tmp_path):
    """Ctrl-C (SIGINT) mid-sweep: exit status 130, the finished points stay in the CSV, and
    --resume computes only the others."""
    import os
    import signal
    import subprocess
    import sys
    import time
    out = tmp_path / "int.csv"
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[1]))
    cmd = [sys.executable, "-m", "bowsynth.cli", "sweep", "flattening", "--param", "mu", "--from", "0.2",
           "--to", "1.2", "--steps", "40", "--duration", "600", "--jobs", "1", "--out", str(out)]
    p = subprocess.Popen(cmd, env=env, stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    t0 = time.time()
    while (not out.exists() or out.read_text().count("\n") < 3) and time.time() - t0 < 120:
        time.sleep(0.05)
    p.send_signal(signal.SIGINT)
    err = p.communicate(timeout=60)[1]
    assert p.returncode == 130, err
    assert err.strip().splitlines()[-1] == "bowsynth: interrupted"
    kept = out.read_text().count("\n") - 1
    assert 2 <= kept < 40
    r = subprocess.run(cmd + ["--resume"], env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert r.stderr.count("] exact mu=") == 40 - kept
    rows = list(csv.DictReader(open(out)))
    assert len(rows) == 40 and len({r["mu"] for r in rows}) == 40


def test_sweep_prints_strict_json_even_where_a_threshold_is_undefined(tmp_path, capsys):
    """A loop that never reaches Helmholtz motion going up has no upward threshold: null, not NaN."""
    from bowsynth.cli import main

    def no_constants(name):
        raise AssertionError(f"non-standard JSON constant {name}")
    out = tmp_path / "loop.csv"
    assert main(["sweep", "hysteresis", "--param", "mu", "--from", "0.02", "--to", "0.05", "--steps", "2",
                 "--jobs", "1", "--out", str(out)]) == 0
    summary = json.loads(capsys.readouterr().out, parse_constant=no_constants)["summary"]["exact"]
    assert summary["threshold_up"] is None
    json.loads((tmp_path / "loop.csv.json").read_text(), parse_constant=no_constants)
