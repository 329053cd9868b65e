"""Write four short MIDI files that show what ``bowsynth midi`` does with bow controllers.

    python3 examples/midi/make_examples.py [FOLDER]      # default: examples/midi
    bowsynth midi examples/midi/scale_crescendo.mid
    bowsynth midi examples/midi/double_stops.mid
    bowsynth midi examples/midi/force_ramp.mid --report force_ramp.json
    bowsynth midi examples/midi/legato_bend.mid

* ``scale_crescendo.mid``: a D major scale on the violin (program 40), the bow
  velocity on CC2 and the bow force on CC16 rising together from 25 to 100 and
  falling back (crescendo and diminuendo at a constant force / speed ratio, so
  every note keeps Helmholtz motion; with CC2 alone the force would stay the
  bowing model's and the loud notes turn to multiple slip — try it).
* ``double_stops.mid``: a two-voice passage on one violin channel, the notes
  of each pair struck together (double stops on neighbouring strings).
* ``force_ramp.mid``: one held open D4 with a constant bow velocity (CC2 = 64)
  and the bow force (CC16) ramped slowly from 2 up to 127 and back down over
  8 s.  The report's ``helmholtz_force_start`` and ``helmholtz_force_end``
  give the force at which Helmholtz motion appears going up and the (lower)
  force at which it dies going down: the hysteresis.
* ``legato_bend.mid``: a slurred melody (overlapping notes: one bow, the
  finger moves) with a pitch-bend glide (RPN 0 set to 2 semitones) and
  vibrato on CC1.
"""
import sys
from pathlib import Path

import mido

TPB = 480


def save(path, events, tempo=500000):
    """events: (absolute tick, mido message) -> a type-1 file with a tempo track."""
    mf = mido.MidiFile(type=1, ticks_per_beat=TPB)
    mf.tracks.append(mido.MidiTrack([mido.MetaMessage("set_tempo", tempo=tempo, time=0)]))
    tr = mido.MidiTrack()
    now = 0
    for at, m in sorted(events, key=lambda e: e[0]):
        tr.append(m.copy(time=at - now))
        now = at
    mf.tracks.append(tr)
    mf.save(str(path))


def cc(c, v):
    return mido.Message("control_change", control=c, value=int(v))


def note(t, key, dur, vel=80):
    return [(t, mido.Message("note_on", note=key, velocity=vel)), (t + dur, mido.Message("note_off", note=key))]


def scale_crescendo():
    ev = [(0, mido.Message("program_change", program=40))]
    keys = [62, 64, 66, 67, 69, 71, 73, 74, 73, 71, 69, 67, 66, 64, 62]
    n = len(keys)
    for i, k in enumerate(keys):
        ev += note(i * TPB, k, TPB - 40)
    for t in range(0, n * TPB, 40):               # CC2: 25 -> 100 -> 25
        x = t / (n * TPB)
        v = 25 + 75 * (1 - abs(2 * x - 1))
        ev += [(t, cc(2, v)), (t, cc(16, v))]
    return ev


def double_stops():
    ev = [(0, mido.Message("program_change", program=40))]
    pairs = [(62, 69), (64, 71), (66, 74), (67, 76), (69, 76), (66, 74), (64, 73), (62, 74)]
    for i, (a, b) in enumerate(pairs):
        ev += note(i * TPB, a, TPB - 60, 75)
        ev += note(i * TPB, b, TPB - 60, 75)
    return ev


def force_ramp():
    ev = [(0, mido.Message("program_change", program=40)), (0, cc(2, 64)), (0, cc(16, 2))]
    ev += note(1, 62, 16 * TPB)                   # 8 s at 120 bpm
    half = 8 * TPB
    for t in range(0, 2 * half + 1, 24):
        x = t / half
        ev.append((t, cc(16, 2 + 125 * (x if x <= 1 else 2 - x))))
    return ev


def legato_bend():
    ev = [(0, mido.Message("program_change", program=40)),
          (0, cc(101, 0)), (0, cc(100, 0)), (0, cc(6, 2)), (0, cc(38, 0)), (0, cc(1, 0))]
    melody = [(69, 480), (71, 240), (72, 240), (74, 720), (72, 240), (71, 480), (69, 960)]
    t = 0
    for i, (k, d) in enumerate(melody):
        ev += note(t, k, d + (30 if i < len(melody) - 1 else 0), 70)    # overlap: slurred
        t += d
    d5 = 480 + 240 + 240               # the long D5 (720 ticks): glide up a semitone and back inside it
    for j in range(0, 241, 10):
        ev.append((d5 + 120 + j, mido.Message("pitchwheel", pitch=min(8191, int(4096 * j / 240)))))
        ev.append((d5 + 360 + j, mido.Message("pitchwheel", pitch=int(4096 * (1 - j / 240)))))
    for j in range(0, 481, 20):        # vibrato fades in on the last note
        ev.append((t - 960 + j, cc(1, 100 * j / 480)))
    return ev


def main(folder=None):
    d = Path(folder) if folder else Path(__file__).resolve().parent
    d.mkdir(parents=True, exist_ok=True)
    for name, ev in (("scale_crescendo", scale_crescendo()), ("double_stops", double_stops()),
                     ("force_ramp", force_ramp()), ("legato_bend", legato_bend())):
        save(d / f"{name}.mid", ev)
        print(d / f"{name}.mid")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else None)
