"""Pinned renders: what the tests pin, and how a render is compared with its pin.

A pin used to be the sha256 of the float64 samples.  That holds bit for bit only on machines
whose numpy takes the same SIMD paths: numpy dispatches its float64 sin, exp2, i0, power ...
on the CPU's features (X86_V3 = AVX2 and X86_V4 = AVX-512 give different last bits), and
they feed the engine through the band-limiting tables, the vibrato and the MIDI pitch.  On a
machine without AVX-512 every band-limited pin and the vibrato's failed while the point
values of the other renders held bit for bit.  Forcing numpy's baseline SIMD
(NPY_DISABLE_CPU_FEATURES=X86_V3) moves the renders by 1e-13 .. 5e-11 of their peak.

So a pin is now a fingerprint: the render's shape and peak, 1024 samples at evenly spaced
positions, and eight projections on fixed pseudo-random +-1 sequences (every sample counts in
them).  A render matches its pin when the samples agree to PIN_TOL of the peak and the
projections to PIN_TOL of the peak times sqrt(size) (rounding differences add up like a
random walk).  PIN_TOL = 1e-8 is 200x the largest rounding spread measured and 100x below the
smallest change of the model any re-pin recorded (1e-6): a change of the model moves the
pins, a change of rounding does not.  Bit-identical determinism within a machine (block
size, banks against lone voices) is tested where it belongs, without pins.

Recording (only on purpose, for a change of the model, said in the commit):
``PYTHONPATH=. python3 tests/pins.py`` rewrites tests/data/render_pins.json.
"""
import json
import math
from pathlib import Path

import numpy as np

PIN_TOL = 1e-8
N_SAMPLES = 1024
N_PROJ = 8
PIN_FILE = Path(__file__).resolve().parent / "data" / "render_pins.json"
MIDI_DIR = Path(__file__).resolve().parents[1] / "examples" / "midi"

# render_full's keyword arguments of each pinned render (tests/test_render_pinned.py); the
# three marked band-limited are pinned with and without bandlimit
RENDERS = {
    "default": dict(preset="default", duration=0.3),
    "vib_gliss": dict(preset="violin_a", duration=0.4,
                      controls={"pitch": "0:0, 0.1:0, 0.3:2", "vibrato_rate": 6.0,
                                "vibrato_depth": "0:0, 0.1:20"}),
    "rom": dict(preset="default", duration=0.15, model="rom"),
    "paper": dict(preset="paper_linear_vw", duration=0.2, gain=0.0),
    "cello_body_friction": dict(preset="cello_c", duration=0.3, output="friction"),
}
BANDLIMITED = ("default", "vib_gliss", "paper")
MIDI_FILES = ("double_stops.mid", "legato_bend.mid")   # render_midi(tail=1.0), both ways


def _projections(a):
    out = []
    for k in range(N_PROJ):
        r = np.random.default_rng(1000 + k).integers(0, 2, a.size) * 2.0 - 1.0
        out.append(float(np.dot(a, r)))
    return out


def fingerprint(y):
    """The pin of the samples y (any shape, compared as float64 in C order)."""
    a = np.ascontiguousarray(y, dtype=np.float64).ravel()
    idx = np.unique(np.linspace(0, a.size - 1, N_SAMPLES).round().astype(np.int64))
    return {"shape": list(np.shape(y)), "peak": float(np.max(np.abs(a))),
            "samples": [float(v) for v in a[idx]], "projections": _projections(a)}


def load_pins():
    return json.loads(PIN_FILE.read_text())


def assert_pinned(y, key, pins=None):
    """Assert that the samples y match pin ``key`` (see the module docstring)."""
    pin = (pins or load_pins())[key]
    a = np.ascontiguousarray(y, dtype=np.float64).ravel()
    assert list(np.shape(y)) == pin["shape"], (key, np.shape(y), pin["shape"])
    assert np.all(np.isfinite(a)), key
    got = fingerprint(y)
    tol = PIN_TOL * pin["peak"]
    ds = float(np.max(np.abs(np.subtract(got["samples"], pin["samples"]))))
    dp = float(np.max(np.abs(np.subtract(got["projections"], pin["projections"]))))
    assert ds <= tol, f"{key}: samples moved by {ds / pin['peak']:.3g} of the peak (pin tolerance {PIN_TOL})"
    assert dp <= tol * math.sqrt(a.size), (
        f"{key}: projections moved by {dp / (pin['peak'] * math.sqrt(a.size)):.3g} of peak * sqrt(size)")


def pin_keys():
    """Every pin's key, in order: each render of RENDERS (and "/bandlimited" for BANDLIMITED),
    then "midi/" + each of MIDI_FILES, point values and band-limited."""
    keys = []
    for case in RENDERS:
        keys += [case] + ([case + "/bandlimited"] if case in BANDLIMITED else [])
    for name in MIDI_FILES:
        keys += ["midi/" + name, "midi/" + name + "/bandlimited"]
    return keys


def render_pin(key):
    """The samples pin ``key`` is of (the recorder's and the tests' one way to make them)."""
    bandlimit = key.endswith("/bandlimited")
    name = key[:-len("/bandlimited")] if bandlimit else key
    if name.startswith("midi/"):
        from bowsynth.midi import render_midi
        return render_midi(MIDI_DIR / name[len("midi/"):], tail=1.0, bandlimit=bandlimit).samples
    from bowsynth.audio import render_full
    return render_full(**RENDERS[name], **({} if bandlimit else {"bandlimit": False})).samples


if __name__ == "__main__":
    pins = {key: fingerprint(render_pin(key)) for key in pin_keys()}
    PIN_FILE.parent.mkdir(exist_ok=True)
    PIN_FILE.write_text(json.dumps(pins, indent=0) + "\n")
    print(f"{len(pins)} pins written to {PIN_FILE}")
