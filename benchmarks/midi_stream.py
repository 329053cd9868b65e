"""Worst-case time of one 128-sample block of the MIDI stream with 16 active voices.

Four violin channels each hold a four-note chord (G3 D4 A4 E5 + a fifth up:
every string of every instrument bowed, 16 exact voices) at 48 kHz, 2x
oversampling; after 0.3 s of settling, every 128-sample ``MidiStream.process``
call is timed for ``--seconds``; with ``--vibrato`` CC1 is on (the pitch row
changes every sample).  Prints JSON: worst, 99th percentile and median block
time as a fraction of the block's duration (128 / 48000 s = 2.67 ms).

    PYTHONPATH=$PWD python3 benchmarks/midi_stream.py [--seconds 3] [--vibrato]
"""
import argparse
import json
import time

import mido
import numpy as np

from bowsynth.stream import MidiStream


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=3.0)
    ap.add_argument("--vibrato", action="store_true")
    ap.add_argument("--block", type=int, default=128)
    a = ap.parse_args(argv)
    fs, n = 48000, a.block
    st = MidiStream(fs, oversample=2, plan={ch: "violin" for ch in range(4)})
    msgs = []
    for ch in range(4):
        if a.vibrato:
            msgs.append((0, mido.Message("control_change", channel=ch, control=1, value=80)))
        for key in (55 + ch, 62 + ch, 69 + ch, 76 + ch):     # one note per string
            msgs.append((0, mido.Message("note_on", channel=ch, note=key, velocity=80)))
    st.process(n, msgs)
    for _ in range(int(0.3 * fs / n)):
        st.process(n)
    active = sum(s.active for p in st.performer.pools() for s in p.strings)
    times = []
    for _ in range(int(a.seconds * fs / n)):
        t0 = time.perf_counter()
        st.process(n)
        times.append(time.perf_counter() - t0)
    t = np.array(times) / (n / fs)
    print(json.dumps({"voices": int(active), "block": n, "fs": fs, "oversample": 2,
                      "vibrato": a.vibrato, "worst_block_fraction": float(t.max()),
                      "p99_block_fraction": float(np.percentile(t, 99)),
                      "median_block_fraction": float(np.median(t)), "blocks": int(t.size)}))


if __name__ == "__main__":
    main()
