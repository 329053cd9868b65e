"""Real-time factor of ``render_midi`` on a 3-minute, 4-voice string-quartet MIDI file.

The file (written with mido, seeded): violin I, violin II, viola, cello on
channels 1-4 (programs 40, 40, 41, 42), each a random walk of notes of 0.25 -
1 s (violin I up to A5), key velocities 50-100, every fourth note slurred,
no bow controllers; 96 bpm with a tempo change every 30 s.  Prints JSON with
the audio duration, the render time (wall clock, numba kernels compiled
beforehand) and the real-time factor (audio seconds per second of compute).

    PYTHONPATH=$PWD python3 benchmarks/midi_realtime.py [--minutes 3]
"""
import argparse
import json
import tempfile
import time
from pathlib import Path

import mido
import numpy as np

from bowsynth.midi import render_midi

PARTS = ((0, 40, 67, 57, 81), (1, 40, 62, 55, 76), (2, 41, 55, 48, 69), (3, 42, 43, 36, 57))


def quartet(path, minutes, seed=0):
    rng = np.random.default_rng(seed)
    tpb = 480
    mf = mido.MidiFile(type=1, ticks_per_beat=tpb)
    cond = mido.MidiTrack()
    mf.tracks.append(cond)
    seg = int(30 * 96 / 60 * tpb)                  # 30 s at 96 bpm
    total = int(minutes * 60 * 96 / 60 * tpb)
    for k, t in enumerate(range(0, total, seg)):
        cond.append(mido.MetaMessage("set_tempo", tempo=mido.bpm2tempo(96 + (4 if k % 2 else 0)),
                                     time=0 if k == 0 else seg))
    for ch, program, start, lo, hi in PARTS:
        ev = [(0, 0, mido.Message("program_change", channel=ch, program=program))]
        key, t = start, 0
        while t < total:
            dur = int(rng.choice([120, 240, 480]))
            key = int(np.clip(key + rng.integers(-4, 5), lo, hi))
            vel = int(rng.integers(50, 101))
            end = t + dur + (20 if rng.random() < 0.25 else -30)      # overlap: slur; else a gap
            ev.append((t, 1, mido.Message("note_on", channel=ch, note=key, velocity=vel)))
            ev.append((end, 0, mido.Message("note_off", channel=ch, note=key)))
            t += dur
        tr = mido.MidiTrack()
        mf.tracks.append(tr)
        now = 0
        for at, _, m in sorted(ev, key=lambda e: (e[0], e[1])):
            tr.append(m.copy(time=at - now))
            now = at
    mf.save(str(path))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=3.0)
    a = ap.parse_args(argv)
    d = Path(tempfile.mkdtemp())
    quartet(d / "warm.mid", 0.05)
    render_midi(d / "warm.mid", tail=0.5)               # compile the kernels
    quartet(d / "quartet.mid", a.minutes)
    t0 = time.perf_counter()
    r = render_midi(d / "quartet.mid")
    el = time.perf_counter() - t0
    regimes = {}
    for n in r.notes:
        regimes[n["regime"]] = regimes.get(n["regime"], 0) + 1
    print(json.dumps({"audio_seconds": r.info["duration_s"], "render_seconds": el,
                      "realtime_factor": r.info["duration_s"] / el, "oversample": r.info["oversample"],
                      "notes": len(r.notes), "regimes": regimes}))


if __name__ == "__main__":
    main()
