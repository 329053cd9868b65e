"""`exact` at the coarse steps of high notes, against the 800-mode string (found in session 12).

The accuracy grid (benchmarks/exact_grid.py) runs at dt = 2*220/48000 (218 samples per period).
A violin A4 at 48 kHz runs at dt = 0.0183, an A5 at 0.0367 (54 samples per period), and the
render oversamples only as far as the delay lines need (``audio.needed_oversampling``).  This
script bows the violin_a preset's dimensionless string (mu x 0.6 and x 1.0, v0, beta 0.005,
hyperbolic 0.5, vc 0.3 v0) from rest at bow positions xi, with ``exact`` at five steps and the
modal string (N = 800, dt = 1/4000), measured as the grid does (T = 240, window 40).

Run: ``PYTHONPATH=. python3 benchmarks/exact_coarse_step.py [xi ...]`` (default 0.2 0.3; about
a minute per xi).
"""
import sys

from bowsynth.analysis import analyse_events, events_of
from bowsynth.engine import simulate
from bowsynth.errors import ParameterError
from bowsynth.presets import load_preset
from bowsynth.reference.modal import modal_string

T, W = 240.0, 40.0
STEPS = (0.0367, 0.0275, 0.0183, 0.00917, 0.0046)   # A5, E5, A4, A3 at 48 kHz, and half of A3's


def show(a):
    return f"{a['regime']} k={a.get('k')} {a['cents']:+.2f}c"


def main(xis):
    par = load_preset("violin_a").engine_params("exact")
    print("xi    force | " + " | ".join(f"exact dt {dt}" for dt in STEPS) + " | string")
    for xi in xis:
        for fm in (0.6, 1.0):
            p = dict(par, xi=xi, mu=par["mu"] * fm, Gamma=0.0)
            cols = []
            for dt in STEPS:
                try:
                    r = simulate("exact", p, T, dt=dt, outputs=["bridge_force"])
                    cols.append(show(analyse_events(*events_of(r), p["beta"], T, T - W)))
                except ParameterError:
                    cols.append("(lines too short)")
            m = modal_string(p["mu"], p["v0"], xi, beta=p["beta"], friction=p["friction"], n_modes=800,
                             dt=1 / 4000, duration=T, output_every=50)
            cols.append(show(analyse_events(*events_of(m), p["beta"], T, T - W)))
            print(f"{xi:<5} x{fm:<4} | " + " | ".join(cols), flush=True)


if __name__ == "__main__":
    main([float(x) for x in sys.argv[1:]] or [0.2, 0.3])
