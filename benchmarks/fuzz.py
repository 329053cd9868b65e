"""Fuzz bowsynth outside the test suite: thousands of hostile inputs, each of which must
give a result or a BowsynthError (the command line: status 0 or 2 with one line), never
another exception, a crash or a hang (a case running longer than --timeout seconds).

    PYTHONPATH=. python3 benchmarks/fuzz.py --cases 1000 --seed 1

Seven families, ``--cases`` each: mutated presets (structural and byte-level), mutated
control files (TOML and JSON), byte-level mutants of a small multi-track MIDI file, random
valid engine runs (finite, independent of the
block size), the engine API with hostile values, the command line with hostile
arguments, and (a quarter as many: they are slow) points of the issue's grid of extreme
parameters.  Prints the outcome counts per family and every failure with the seed that
reproduces it; exit status 1 if there was any.
"""
from __future__ import annotations

import argparse
import contextlib
import io
import json
import random
import signal
import sys
import tempfile
import time
import traceback
import warnings
from collections import Counter
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))

from mutate import (CONTROL_JSON, CONTROL_TOML, PRESETS, check_control_file,  # noqa: E402
                    check_midi_file, check_preset_file, midi_seed_file, mutate_bytes, mutate_structure)

from bowsynth.cli import main as cli_main  # noqa: E402
from bowsynth.engine import Voice, simulate  # noqa: E402
from bowsynth.errors import BowsynthError  # noqa: E402
from bowsynth.warmup import warmup  # noqa: E402

HOSTILE = [10 ** 400, -10 ** 400, float("nan"), float("inf"), -float("inf"), 1e-308, 5e-324,
           -5e-324, 0, 0.0, -1, 1, 2, 1e308, True, None, "0.1", "", [0.1], {"a": 1}, b"x",
           np.float32(0.5), np.int64(3), np.array([0.1, 0.2]), 1e-200, 0.999999999, 1e6]


class Hang(Exception):
    pass


def _alarm(signum, frame):
    raise Hang


def fuzz_presets(rng, tmp):
    preset = rng.choice(PRESETS)
    text = preset.read_text()
    data = mutate_bytes(text.encode(), rng) if rng.random() < 0.5 else mutate_structure(text, rng).encode()
    path = tmp / "mutant.toml"
    path.write_bytes(data)
    return check_preset_file(path)


def fuzz_controls(rng, tmp):
    as_json = rng.random() < 0.5
    text = CONTROL_JSON if as_json else CONTROL_TOML
    if rng.random() < 0.5:
        data = mutate_bytes(text.encode(), rng)
    else:
        data = mutate_structure(text, rng, as_json).encode()
    path = tmp / ("mutant.json" if as_json else "mutant.toml")
    path.write_bytes(data)
    return check_control_file(path)


def fuzz_valid_runs(rng, tmp):
    model = rng.choice(["exact", "rom"])
    dt = rng.uniform(0.004, 0.03)
    law = rng.choice(["coulomb", {"law": rng.choice(["hyperbolic", "exponential"]),
                                  "ratio": rng.uniform(0, 1), "vc": 10 ** rng.uniform(-3, 0)}])
    p = {"mu": 10 ** rng.uniform(-2, 1), "v0": rng.uniform(-0.5, 0.5), "xi": rng.uniform(0.1, 0.9),
         "beta": rng.choice([0.0, 1e-300, 10 ** rng.uniform(-6, -0.5)]),
         "Gamma": rng.choice([0.0, 10 ** rng.uniform(-2, 1)]), "friction": law}
    n = rng.randint(10, 400)
    knots = [rng.uniform(-0.5, 0.5) for _ in range(rng.randint(2, 6))]
    controls = {"v0": np.interp(np.linspace(0, 1, n), np.linspace(0, 1, len(knots)), knots)}
    if rng.random() < 0.5:
        controls["mu"] = np.interp(np.linspace(0, 1, n), [0, 1], [p["mu"], rng.uniform(0, 3)])
    if rng.random() < 0.3:
        controls["xi"] = np.interp(np.linspace(0, 1, n), [0, 1], [p["xi"], rng.uniform(0.1, 0.9)])
    if rng.random() < 0.3:                          # a glide, up to a fifth either way
        controls["dt"] = dt * 2.0 ** (rng.uniform(-7, 7) / 12 * np.linspace(0, 1, n))
    try:
        a = simulate(model, p, n * dt, dt=dt, controls=controls)
    except BowsynthError:
        return "error"
    b = simulate(model, p, n * dt, dt=dt, controls=controls, block_size=rng.randint(1, 97))
    for k, x in a.signals.items():
        assert np.all(np.isfinite(x)), k
        assert np.array_equal(x, b.signals[k]), f"{k} depends on the block size"
    return "ok"


def fuzz_api(rng, tmp):
    p = {"mu": 0.8, "v0": 0.1, "xi": 0.2, "beta": 0.01, "Gamma": 0.0,
         "friction": {"law": "hyperbolic", "ratio": 0.5, "vc": 0.05}}
    kw = {"dt": 0.01}
    duration = 1.0
    controls = {}
    for _ in range(rng.randint(1, 3)):
        where = rng.randrange(5)
        v = rng.choice(HOSTILE)
        if where == 0:
            p[rng.choice(list(p))] = v
        elif where == 1:
            p["friction"] = rng.choice([v, {"law": "hyperbolic", "ratio": v, "vc": 0.05},
                                        {"law": "exponential", "ratio": 0.5, "vc": v}])
        elif where == 2:
            kw["dt"] = v
        elif where == 3:
            duration = v
        else:
            controls[rng.choice(["v0", "mu", "xi", "beta", "ratio", "vc", "dt", "bogus"])] = \
                rng.choice([v, lambda t, v=v: v, lambda t: np.zeros((2, 2)), np.full(3, 0.1)])
    model = rng.choice(["exact", "rom", "exact", 3])
    try:
        if rng.random() < 0.2:
            voice = Voice(model, p, dt=kw["dt"], max_delay=rng.choice([None, v, 1e12, 500]))
            voice.process(rng.choice([0, 5, -1, 2.5, 10 ** 30]))
            voice.set_state(rng.choice([voice.get_state(), {"bogus": 1}, {"xf": np.zeros(3)},
                                        {"xf": ["x"] * voice.xf.size}, [1, 2]]))
            return "ok"
        r = simulate(model, p, duration, controls=controls or None, **kw)
    except BowsynthError:
        return "error"
    assert all(np.all(np.isfinite(x)) for x in r.signals.values())
    return "ok"


GRID = {"beta": [0.0, 1e-300, 1e-200, 1e-100, 1e-20, 1e-6, 0.01, 0.3, 0.9, 0.999],
        "xi": [1e-4, 0.01, 0.2, 0.5, 0.9, 0.9999], "mu": [1e-6, 0.01, 1.0, 10.0, 100.0],
        "Gamma": [0.0, 1.0, 1e4], "dt": [1e-5, 1e-3, 0.05, 0.5]}
GRID_LAWS = ["coulomb", {"law": "hyperbolic", "ratio": 0.5, "vc": 0.05},
             {"law": "exponential", "ratio": 0.2, "vc": 1e-3}]


def fuzz_extreme_grid(rng, tmp):
    """A point of the issue's grid (beta 1e-300..0.999, xi 1e-4..0.9999, mu 1e-6..100,
    Gamma up to 1e4, dt 1e-5..0.5), 300 steps: finite output or a BowsynthError."""
    p = {k: rng.choice(v) for k, v in GRID.items() if k != "dt"}
    p["v0"] = rng.choice([0.1, -0.3, 1e-3])
    p["friction"] = rng.choice(GRID_LAWS)
    dt = rng.choice(GRID["dt"])
    try:
        r = simulate(rng.choice(["exact", "rom"]), p, 300 * dt, dt=dt)
    except BowsynthError as e:
        return type(e).__name__
    assert all(np.all(np.isfinite(x)) for x in r.signals.values())
    return "ok"


CLI_VALUES = ["0", "-1", "1e-5", "0.01", "0.02", "nan", "inf", "-inf", "1" * 500, "1e400",
              "0:0, 0.01:0.1", "0:1, 0:2, 0:3", "0:0, 1:x", "x", "", "5e-324", "1e-308", "\x00",
              "é" * 300, "0:0 lin, 0.01:1 exp", "[1]", "2", "60", "-48", "1200"]
CLI_VALID = {"--fs": ["8000", "44100", "96000"], "--model": ["exact", "rom"],
             "--v0": ["0:0, 0.01:0.1", "0.05", "-0.2"], "--bow-force": ["0.5", "0:1, 0.01:0"],
             "--position": ["0.1", "0.3", "0:0.1, 0.02:0.2"], "--pitch": ["0", "7", "0:0, 0.01:12"],
             "--vibrato-rate": ["5", "0"], "--vibrato-depth": ["0", "30"], "--attack": ["0", "0.005"],
             "--release": ["0", "0.005"], "--output": ["bridge_force", "friction", "contact_velocity"],
             "--subtype": ["PCM_16", "PCM_24", "FLOAT"], "--normalize": ["-1", "-20"],
             "--gain": ["0", "20"], "--oversample": ["2", "4"], "--body": ["none", "violin", "cello"],
             "--highpass": ["0", "20"], "--seed": ["0", "7"]}
CLI_OPTS = ["--fs", "--model", "--v0", "--bow-force", "--position", "--pitch", "--vibrato-rate",
            "--vibrato-depth", "--attack", "--release", "--output", "--subtype", "--normalize",
            "--gain", "--oversample", "--body", "--highpass", "--seed", "--preset", "--controls"]


def fuzz_cli(rng, tmp):
    bad_out = ["o.mp3", "nope/o.wav", "n" * 260 + ".wav", "a\0.wav", "d" * 300 + "/x.wav", "o.wav/x.wav"]
    argv = ["render", "--duration", rng.choice(["0.01", "0.005", "0.02", "1e-5", "-1", "nan"]),
            "--out", str(tmp / ("o.wav" if rng.random() < 0.7 else rng.choice(bad_out))), "-f"]
    for _ in range(rng.randint(0, 4)):
        opt = rng.choice(CLI_OPTS)
        if opt == "--preset":
            val = rng.choice(["default", "violin_e", "paper_gamma10", "nosuch", "/dev/zero", "x" * 5000])
        elif opt == "--controls":
            val = rng.choice(["/dev/zero", str(tmp), "/nonexistent.toml", "a\0b.toml"])
        elif rng.random() < 0.7:                  # mostly valid, so that renders run too
            val = rng.choice(CLI_VALID[opt])
        else:
            val = rng.choice(CLI_VALUES)
        argv += [opt, val]
    if rng.random() < 0.1:
        argv = ["bench", "--seconds", rng.choice(["inf", "nan", "-1", "1e-9", "1e400"])]
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        rc = cli_main(argv)
    text = err.getvalue()
    assert rc in (0, 2), f"status {rc}: {text.strip()[:300]}"
    if rc == 2:
        lines = [ln for ln in text.splitlines() if not ln.startswith("bowsynth: warning:")]
        assert len(lines) == 1 and len(lines[0]) < 700, text[:300]
    return "ok" if rc == 0 else "exit-2"


def fuzz_midi(rng, tmp):
    path = tmp / "mutant.mid"
    path.write_bytes(mutate_bytes(_MIDI, rng))
    return check_midi_file(path)


_MIDI = midi_seed_file()
FAMILIES = {"presets": fuzz_presets, "control_files": fuzz_controls, "midi": fuzz_midi,
            "valid_runs": fuzz_valid_runs,
            "api": fuzz_api, "cli": fuzz_cli, "extreme_grid": fuzz_extreme_grid}
#: the grid's points are slow (dt = 1e-5 fits loss kernels of 50000 taps: ~4 s): a quarter
SHARE = {"extreme_grid": 0.25}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=1000, help="cases per family (default %(default)s)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--timeout", type=float, default=60.0, help="seconds before a case is a hang")
    ap.add_argument("--only", choices=sorted(FAMILIES), action="append")
    a = ap.parse_args(argv)
    # compile (or load from numba's cache) every kernel before any case's clock starts: a cold
    # cache takes minutes, which a case's --timeout would report as a hang
    print("warming the kernels ...", flush=True)
    warmup()
    signal.signal(signal.SIGALRM, _alarm)
    failures = []
    report = {}
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        for fam, fn in FAMILIES.items():
            if a.only and fam not in a.only:
                continue
            counts = Counter()
            t0 = time.perf_counter()
            for i in range(max(1, int(a.cases * SHARE.get(fam, 1.0)))):
                seed = a.seed * 1_000_003 + i
                rng = random.Random(f"{fam}-{seed}")
                signal.setitimer(signal.ITIMER_REAL, a.timeout)
                try:
                    with warnings.catch_warnings():
                        warnings.simplefilter("ignore")
                        counts[fn(rng, tmp)] += 1
                except Hang:
                    counts["HANG"] += 1
                    failures.append((fam, seed, "hang"))
                except Exception as e:          # the failures this script looks for
                    counts["FAIL"] += 1
                    failures.append((fam, seed, f"{type(e).__name__}: {str(e)[:200]}",
                                     traceback.format_exc(limit=-3)))
                finally:
                    signal.setitimer(signal.ITIMER_REAL, 0)
                for f in tmp.iterdir():
                    if f.is_file() or f.is_symlink():
                        f.unlink()
            report[fam] = dict(counts, seconds=round(time.perf_counter() - t0, 1))
            print(f"{fam:14s} {dict(counts)}  ({report[fam]['seconds']} s)", flush=True)
    for f in failures:
        print("FAILURE", *f, sep="\n  ")
    print(json.dumps({"cases_per_family": a.cases, "seed": a.seed, "results": report,
                      "failures": len(failures)}))
    return 1 if failures else 0


if __name__ == "__main__":
    raise SystemExit(main())
