"""The level step of tests/test_midi.py::test_level_follows_cc2_bow_velocity against the string.

A violin D4 (program 40, velocity 80) bowed with CC2 = 40, then 70 from 0.5 s to 1.0 s: the bow
velocity steps by 70/40 at the same force.  This script plays the same step on the 800-mode
string (``bowsynth.reference.modal_string``, dt = 1/4000) and on ``exact`` (``simulate``, the
audio step), both from rest with the note's mu, xi, beta and friction law, and prints the rms
ratio of the windows 0.75-0.98 s and 0.25-0.48 s: of the bridge force, of the bridge force
through the violin body filter (``dsp.BodyFilter`` at 48 kHz, as the render), and of the
render itself.  About a minute.

Run: ``PYTHONPATH=. python3 benchmarks/midi_level_reference.py``
"""
import tempfile
from pathlib import Path

import mido
import numpy as np

from bowsynth.dsp import BodyFilter
from bowsynth.engine import simulate
from bowsynth.midi import render_midi
from bowsynth.presets import load_preset
from bowsynth.reference.modal import modal_string

FS = 48000


def level_step_midi(path):
    mf = mido.MidiFile(ticks_per_beat=480)
    meta = mido.MidiTrack()
    meta.append(mido.MetaMessage("set_tempo", tempo=500000, time=0))
    tr = mido.MidiTrack()
    for delta, m in [(0, mido.Message("program_change", program=40)),
                     (0, mido.Message("control_change", control=2, value=40)),
                     (0, mido.Message("note_on", note=62, velocity=80)),
                     (480, mido.Message("control_change", control=2, value=70)),
                     (480, mido.Message("note_off", note=62, velocity=64))]:
        tr.append(m.copy(time=delta))
    mf.tracks += [meta, tr]
    mf.save(path)
    return path


def main():
    with tempfile.TemporaryDirectory() as d:
        r = render_midi(level_step_midi(Path(d) / "cc2.mid"), tail=0.2, fs=FS)
    note = r.notes[0]
    pre = load_preset("violin_d")
    f0 = pre.f0_hz
    par = pre.engine_params("exact")
    mu = pre.mu_of(note["bow_force_N"])
    v1, v2 = pre.v0_of(note["bow_velocity_min_m_s"]), pre.v0_of(note["bow_velocity_max_m_s"])
    tc, T = 2 * f0 * 0.5, 2 * f0 * 1.0        # dimensionless: the period at rest is 2
    print(f"mu {mu:.6g}, v0 {v1:.6g} -> {v2:.6g}, xi {par['xi']}, beta {par['beta']}, {par['friction']}")

    def ratio(t, y):
        def rms(a, b):
            m = (t >= 2 * f0 * a) & (t < 2 * f0 * b)
            return np.sqrt(np.mean((y[m] - y[m].mean()) ** 2))
        return rms(0.75, 0.98) / rms(0.25, 0.48)

    def body(t, y):
        ts = np.arange(0.0, t[-1], 2 * f0 / FS)
        return ts, BodyFilter("violin", FS).process(np.interp(ts, t, y))

    e = simulate("exact", dict(par, mu=mu, v0=v1), T, dt=2 * f0 / FS,
                 controls={"v0": lambda t: np.where(t < tc, v1, v2)}, outputs=["bridge_force"])
    s = modal_string(mu, [(0.0, v1), (tc, v2)], par["xi"], beta=par["beta"], friction=par["friction"],
                     n_modes=800, dt=1 / 4000, duration=T)
    for name, res in (("modal string", s), ("exact", e)):
        t, y = res.t, res.signals["bridge_force"]
        print(f"{name:13s} bridge force x{ratio(t, y):.3f}, through the body x{ratio(*body(t, y)):.3f}")
    ya = r.samples[:, 0]
    print(f"{'render':13s} audio x{ratio(np.arange(len(ya)) * 2 * f0 / FS, ya):.3f}")


if __name__ == "__main__":
    main()
