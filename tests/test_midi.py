"""bowsynth midi: timing, the performer, the report, the stream, the command line (issue 8).

Every MIDI file is written here with mido (or as raw bytes where mido cannot
write what a test needs: running status, SMPTE division, truncation); audio
is read back with soundfile.  Notes stay below ~480 Hz so that the
performance runs at 2x oversampling and the suite stays fast.
"""
import json
import math
import struct
from fractions import Fraction

import mido
import numpy as np
import pytest
import soundfile as sf

from bowsynth import cli
from bowsynth.errors import InputFileError
from bowsynth.midi import analyse_note, plan_instruments, read_midi, render_midi
from bowsynth.stream import MidiStream, Performer, dynamic_factor, load_map

FS = 48000


def midi_file(path, tracks, tpb=480, type=1):
    """tracks: lists of (delta ticks, mido message) -> a saved MIDI file."""
    mf = mido.MidiFile(type=type, ticks_per_beat=tpb)
    for tr in tracks:
        t = mido.MidiTrack()
        for delta, m in tr:
            t.append(m.copy(time=delta))
        mf.tracks.append(t)
    mf.save(str(path))
    return path


def on(key, vel=80, ch=0):
    return mido.Message("note_on", note=key, velocity=vel, channel=ch)


def off(key, ch=0):
    return mido.Message("note_off", note=key, velocity=64, channel=ch)


def cc(control, value, ch=0):
    return mido.Message("control_change", control=control, value=value, channel=ch)


def tempo(us):
    return mido.MetaMessage("set_tempo", tempo=us)


def prog(p, ch=0):
    return mido.Message("program_change", program=p, channel=ch)


def run_cli(argv, capsys):
    rc = cli.main(argv)
    o, e = capsys.readouterr()
    return rc, o, e


# ---------------------------------------------------------------------------
# timing
# ---------------------------------------------------------------------------
def test_tempo_map_from_any_track_is_integrated_exactly(tmp_path):
    # track 0: 120 bpm, then 90 bpm at beat 2; track 2 (not the first): 200 bpm at beat 3
    t0 = [(0, tempo(500000)), (960, tempo(666667))]
    t1 = [(0, prog(40)), (0, on(62)), (480, off(62)), (480, on(64)), (480, off(64)),
          (240, on(65)), (7, off(65))]
    t2 = [(1440, tempo(300000))]
    p = midi_file(tmp_path / "tempo.mid", [t0, t1, t2])
    sc = read_midi(p, FS)
    ticks = [0, 480, 960, 1440, 1680, 1687]
    # independent: seconds of each tick from the three segments, in exact fractions

    def sec(t):
        s = Fraction(min(t, 960) * 500000, 480)
        if t > 960:
            s += Fraction((min(t, 1440) - 960) * 666667, 480)
        if t > 1440:
            s += Fraction((t - 1440) * 300000, 480)
        return s / 10 ** 6
    want = [round(sec(t) * FS) for t in ticks]
    got = [e[0] for e in sc.events if e[3].type in ("note_on", "note_off")]
    assert got == want
    assert [seg[0] for seg in sc.tempo_map] == [0, 960, 1440]


def test_smpte_division_and_type_2_are_refused(tmp_path):
    p = tmp_path / "smpte.mid"
    trk = bytes([0x00, 0x90, 60, 64, 0x10, 0x80, 60, 0, 0x00, 0xFF, 0x2F, 0x00])
    p.write_bytes(b"MThd" + struct.pack(">IhhH", 6, 0, 1, 0xE728) + b"MTrk" + struct.pack(">I", len(trk)) + trk)
    with pytest.raises(InputFileError, match="SMPTE"):
        read_midi(p)
    q = midi_file(tmp_path / "t2.mid", [[(0, on(60)), (100, off(60))]], type=2)
    with pytest.raises(InputFileError, match="type 2"):
        read_midi(q)


def test_running_status_and_velocity_zero_note_off(tmp_path):
    # raw bytes: one note-on status byte, then three more events in running status;
    # velocity 0 is a note-off
    trk = bytes([0x00, 0x90, 62, 90,      # note on D4
                 0x83, 0x60, 62, 0,        # (running status) D4 vel 0 after 480 ticks
                 0x00, 64, 70,             # (running status) E4 on
                 0x83, 0x60, 64, 0,        # E4 vel 0
                 0x00, 0xFF, 0x2F, 0x00])
    p = tmp_path / "rs.mid"
    p.write_bytes(b"MThd" + struct.pack(">Ihhh", 6, 0, 1, 480) + b"MTrk" + struct.pack(">I", len(trk)) + trk)
    sc = read_midi(p, FS)
    kinds = [(e[0], e[3].type, e[3].note, e[3].velocity) for e in sc.events]
    assert kinds == [(0, "note_on", 62, 90), (24000, "note_on", 62, 0), (24000, "note_on", 64, 70),
                     (48000, "note_on", 64, 0)]
    r = render_midi(p, tail=0.5)
    assert [(n["key"], n["onset_s"], n["release_s"]) for n in r.notes] == [(62, 0.0, 0.5), (64, 0.5, 1.0)]


@pytest.mark.parametrize("data, why", [
    (b"RIFF....WAVEfmt ", "MThd"),
    (b"MThd" + struct.pack(">Ihhh", 6, 1, 2, 480) + b"MTrk" + struct.pack(">I", 40) + bytes([0, 0x90, 60]), "truncated"),
    (b"MThd\x00\x00", "truncated"),
    # a key signature of 7 sharps in mode 161 (found by benchmarks/fuzz.py, seed 2)
    (b"MThd" + struct.pack(">Ihhh", 6, 0, 1, 480) + b"MTrk" + struct.pack(">I", 10)
     + bytes([0, 0xFF, 0x59, 2, 7, 161, 0, 0xFF, 0x2F, 0]), "key"),
])
def test_corrupt_or_truncated_file_one_line_exit_2_no_output(tmp_path, capsys, data, why):
    p = tmp_path / "bad.mid"
    p.write_bytes(data)
    rc, _, err = run_cli(["midi", str(p)], capsys)
    assert rc == 2 and err.count("\n") == 1 and "bad.mid" in err
    assert why in err or why == "MThd"
    assert sorted(q.name for q in tmp_path.iterdir()) == ["bad.mid"]


# ---------------------------------------------------------------------------
# real files: programs, drums, sysex, empty tracks, missing note-off
# ---------------------------------------------------------------------------
def test_general_midi_file_with_drums_sysex_meta_and_a_missing_note_off(tmp_path):
    conductor = [(0, mido.MetaMessage("track_name", name="conductor")), (0, tempo(500000)),
                 (0, mido.MetaMessage("time_signature", numerator=3, denominator=4)),
                 (0, mido.Message("sysex", data=[0x7E, 0x7F, 0x09, 0x01])),   # GM on
                 (0, mido.UnknownMetaMessage(type_byte=0x60, data=(1, 2, 3)))]
    empty = []
    strings = [(0, prog(42, 1)), (0, cc(7, 110, 1)), (0, cc(10, 30, 1)), (0, cc(91, 40, 1)),
               (0, on(50, 70, 1)), (240, off(50, 1)), (0, on(52, 90, 1))]     # no note-off at the end
    drums = [(0, on(36, 100, 9)), (120, off(36, 9)), (0, on(38, 100, 9)), (120, off(38, 9))]
    p = midi_file(tmp_path / "gm.mid", [conductor, empty, strings, drums])
    plan, _, notices = plan_instruments(read_midi(p, FS))
    assert plan == {1: "cello"}
    r = render_midi(p, tail=2.0)
    assert sum("percussion" in n for n in r.notices) == 1
    assert [n["key"] for n in r.notes] == [50, 52]
    assert all(n["instrument"] == "cello" for n in r.notes)
    assert r.notes[1]["release_s"] is not None                    # released at the file's end
    assert any("note-off" in n for n in r.notices)
    assert r.samples.shape[1] == 2 and r.info["duration_s"] < 0.5 + 2.0
    left, right = np.sqrt(np.mean(r.samples ** 2, axis=0))
    assert left > 1.5 * right                                       # CC10 = 30 pans left


def test_programs_map_to_instruments_by_range(tmp_path):
    tr = [(0, prog(48, 0)), (0, on(40, ch=0)), (10, off(40, ch=0)),          # ensemble, low -> cello
          (0, prog(110, 2)), (0, on(70, ch=2)), (10, off(70, ch=2)),         # fiddle -> violin
          (0, prog(0, 3)), (0, on(50, ch=3)), (10, off(50, ch=3)),           # piano, from C3 -> viola
          (0, prog(41, 4)), (0, on(72, ch=4)), (10, off(72, ch=4)),          # viola stays viola
          (0, prog(33, 5)), (0, on(30, ch=5)), (10, off(30, ch=5))]          # bass guitar -> bass
    plan, _, notices = plan_instruments(read_midi(midi_file(tmp_path / "p.mid", [tr]), FS))
    assert plan == {0: "cello", 2: "violin", 3: "viola", 4: "viola", 5: "bass"}
    assert sum("not a string program" in n for n in notices) == 2
    plan2, _, _ = plan_instruments(read_midi(tmp_path / "p.mid", FS), preset="cello_a")
    assert plan2[3] == "cello" and plan2[2] == "violin"


# ---------------------------------------------------------------------------
# the performance, checked from the engine's events and the audio
# ---------------------------------------------------------------------------
def test_onsets_land_on_their_sample_and_notes_play_in_tune(tmp_path):
    # a file without bow controllers, soft (low bow force): Helmholtz motion within a few cents
    tr = [(0, prog(40)), (0, on(62, 30)), (240, off(62)), (5, on(67, 30)), (235, off(67))]
    p = midi_file(tmp_path / "tune.mid", [[(0, tempo(600000))], tr])
    r = render_midi(p, tail=0.3)
    onsets = [0.0, 245 * 0.6 / 480]
    for n, t, key in zip(r.notes, onsets, (62, 67)):
        assert abs(n["onset_s"] - round(t * FS) / FS) < 1e-12
        assert n["regime"] == "helmholtz"
        assert abs(n["cents"]) < 3.0
        assert 0.0 < n["attack_s"] < 0.1
        assert n["f_nominal_hz"] == pytest.approx(440 * 2 ** ((key - 69) / 12), rel=1e-12)
    # the bow starts at the note's internal sample; the bridge force follows after the
    # wave's travel from the bow to the bridge, xi / (2 f0) (the documented attack latency)
    perf = Performer(2 * FS, plan={0: "violin"})
    perf.push(2 * 1000, on(62, 30))
    out = perf.block(4096)
    first = int(np.flatnonzero(np.abs(out).sum(axis=0) > 0)[0])
    d_string = perf.ch[0].pool.strings[1]
    travel = d_string.params["xi"] / (2 * d_string.f0_hz) * 2 * FS
    assert first - 2000 - math.ceil(travel) in (0, 1)


# The level step of a D4 bowed with the bow velocity stepped 40 -> 70 (of 127) at 0.5 s, the force
# kept (the bowing model's; at 100 this force is too low for the speed and the note turns
# raucous): in the ideal Helmholtz motion the bridge force grows 70/40 = 1.75 times.  The audio
# is the bridge force through the violin body, whose tilt weights the upper harmonics, and at the
# same force and a faster bow those grow less than the fundamental.  The 800-mode string bowed
# with this note's mu, xi, beta, law and the two speeds (benchmarks/midi_level_reference.py:
# bowsynth.reference.modal_string, the same windows) grows 1.724x in bridge force and 1.521x
# through the body; `exact` 1.714x and 1.485x, the render 1.50x.  Bounds: the string's 1.52
# within 5 %.
LEVEL_STEP = (1.44, 1.60)


def test_level_follows_cc2_bow_velocity(tmp_path):
    tr = [(0, prog(40)), (0, cc(2, 40)), (0, on(62)), (480, cc(2, 70)), (480, off(62))]
    p = midi_file(tmp_path / "cc2.mid", [[(0, tempo(500000))], tr])
    r = render_midi(p, tail=0.2)
    y = r.samples[:, 0]
    a = np.sqrt(np.mean(y[int(0.25 * FS):int(0.48 * FS)] ** 2))
    b = np.sqrt(np.mean(y[int(0.75 * FS):int(0.98 * FS)] ** 2))
    assert LEVEL_STEP[0] < b / a < LEVEL_STEP[1], b / a
    n = r.notes[0]
    assert n["regime"] == "helmholtz"
    assert n["bow_velocity_min_m_s"] == pytest.approx(2 * 40 / 127 * 0.2, rel=1e-9)   # violin_d speed 0.2
    assert n["bow_velocity_max_m_s"] == pytest.approx(2 * 70 / 127 * 0.2, rel=1e-9)


def test_pitch_bend_with_rpn_range(tmp_path):
    # RPN 0 = 7 semitones; bend +4096/8192 -> +3.5 semitones, set before the note
    tr = [(0, prog(40)), (0, cc(101, 0)), (0, cc(100, 0)), (0, cc(6, 7)), (0, cc(38, 0)),
          (0, mido.Message("pitchwheel", pitch=4096)), (0, on(60, 40)), (480, off(60))]
    p = midi_file(tmp_path / "bend.mid", [tr])
    n = render_midi(p, tail=0.2).notes[0]
    assert n["f_nominal_hz"] == pytest.approx(440 * 2 ** ((60 + 3.5 - 69) / 12), rel=1e-12)
    assert n["regime"] == "helmholtz" and abs(n["cents"]) < 4.0


def test_legato_slurs_chords_double_stop_and_alternating_bows(tmp_path):
    tr = [(0, prog(40)),
          (0, on(62)), (240, on(64)), (20, off(62)), (220, off(64)),      # overlap: slur D4 -> E4
          (10, on(65)), (230, off(65)),                                  # new stroke
          (10, on(62)), (0, on(69)), (240, off(62)), (0, off(69))]       # double stop D4 + A4
    other = [(0, prog(42, 1)), (100, on(50, ch=1)), (300, off(50, ch=1))]  # across channels
    p = midi_file(tmp_path / "leg.mid", [tr, other])
    notes = render_midi(p, tail=0.2).notes
    by = {(n["channel"], n["key"], n["onset_s"]): n for n in notes}
    v = [n for n in notes if n["channel"] == 1]
    assert [n["slurred"] for n in v] == [False, True, False, False, False]
    assert v[0]["string"] == v[1]["string"] == "D4" and v[0]["direction"] == v[1]["direction"]
    assert v[2]["direction"] != v[1]["direction"]
    assert {v[3]["string"], v[4]["string"]} == {"D4", "A4"} and v[3]["direction"] == v[4]["direction"]
    assert v[0]["bow_end_s"] == pytest.approx(240 / 960, abs=1e-9)        # the slur took the bow
    assert [n["instrument"] for n in notes if n["channel"] == 2] == ["cello"]
    assert len(by) == 6


def test_repeated_note_rebows_the_same_string(tmp_path):
    tr = [(0, prog(40)), (0, on(64)), (240, on(64)), (240, off(64)), (0, on(64)), (240, off(64))]
    v = render_midi(midi_file(tmp_path / "rep.mid", [tr]), tail=0.2).notes
    assert [n["string"] for n in v] == ["D4"] * 3 and not any(n["slurred"] for n in v)
    assert [n["direction"] for n in v] == ["down", "up", "down"]
    assert v[0]["bow_end_s"] == pytest.approx(0.25, abs=1e-12)


def test_sustain_pedal_defers_note_off(tmp_path):
    tr = [(0, prog(40)), (0, cc(64, 127)), (0, on(62)), (240, off(62)), (240, cc(64, 0))]
    n = render_midi(midi_file(tmp_path / "sus.mid", [tr]), tail=0.2).notes[0]
    assert n["release_s"] == pytest.approx(0.5, abs=1e-12)


def test_tails_end_and_the_cap_holds(tmp_path):
    tr = [(0, prog(40)), (0, on(62)), (480, off(62))]
    p = midi_file(tmp_path / "tail.mid", [tr])
    r = render_midi(p)                           # -90 dB long before the 10 s cap
    assert 0.5 < r.info["duration_s"] < 2.0
    y = r.samples[:, 0]
    assert np.max(np.abs(y[-480:])) < 1e-3 * np.max(np.abs(y))
    r2 = render_midi(p, tail=0.05)
    assert r2.info["duration_s"] == pytest.approx(0.55, abs=1.0 / FS)


def test_events_after_the_last_note_make_no_sound_and_no_hours_of_silence(tmp_path):
    """A program change 3.7 hours after the last note (a fuzzed file that rendered for minutes):
    once every string is at rest nothing after the last note can sound; when the file goes on
    for more than SILENT_END_S after that, the render ends there, with a notice.  Under the
    sustain pedal the note goes on until the pedal is lifted."""
    tr = [(0, prog(40)), (0, on(62)), (480, off(62)), (480 * 2 * 13000, prog(41))]
    r = render_midi(midi_file(tmp_path / "late.mid", [tr]))
    assert 0.5 < r.info["duration_s"] < 2.0
    assert any("1 events after the last note, up to 13000.5 s, make no sound" in m for m in r.notices)
    tr = [(0, prog(40)), (0, cc(64, 127)), (0, on(62)), (480, off(62)), (480 * 3, cc(64, 0)),
          (480 * 2 * 70, prog(41))]
    r = render_midi(midi_file(tmp_path / "pedal.mid", [tr]), tail=0.2)
    assert r.notes[0]["release_s"] == pytest.approx(2.0, abs=1e-12)
    assert 2.0 < r.info["duration_s"] < 3.5
    # the closing rests of a file (4 s after the last note-off at 0.5 s) are kept
    tr = [(0, prog(40)), (0, on(62)), (480, off(62)), (480 * 8, cc(121, 0))]
    r = render_midi(midi_file(tmp_path / "rests.mid", [tr]), tail=0.2)
    assert r.info["duration_s"] == pytest.approx(4.5, abs=2.0 / FS)


def test_a_performance_longer_than_a_wav_is_refused_before_the_render(tmp_path, capsys):
    """The last note at 5 hours: a stereo 24-bit WAV at 48 kHz holds 4.14 h (32-bit sizes)."""
    tr = [(0, prog(40)), (0, on(62)), (480, off(62)), (480 * 2 * 18000, on(64)), (480, off(64))]
    p = midi_file(tmp_path / "long.mid", [tr])
    with pytest.raises(InputFileError, match="lasts at least 18001 s .* holds at most 14913"):
        render_midi(p)
    rc, _, err = run_cli(["midi", str(p)], capsys)
    assert rc == 2 and err.count("\n") == 1
    assert sorted(q.name for q in tmp_path.iterdir()) == ["long.mid"]


@pytest.mark.parametrize("fit_table", [True, False])
def test_stream_is_block_size_invariant_and_deterministic(fit_table):
    rng = np.random.default_rng(1)
    msgs = [(0, on(62, 60)), (2400, cc(2, 70)), (3000, mido.Message("pitchwheel", pitch=3000)),
            (4100, cc(1, 90)), (6000, on(67, 100)), (9000, off(62)), (9001, cc(10, 20)),
            (12000, off(67)), (12500, cc(4, 30)), (13000, on(64, 50)), (15000, off(64))]
    total = 16000

    def run(sizes):
        st = MidiStream(FS, oversample=2, plan={0: "violin"}, fit_table=fit_table)
        out, pos, k = [], 0, 0
        while pos < total:
            n = min(sizes[k % len(sizes)], total - pos)
            k += 1
            block = [(t - pos, m) for t, m in msgs if pos <= t < pos + n]
            out.append(st.process(n, block))
            pos += n
        return np.concatenate(out)

    ref = run([128])
    assert np.max(np.abs(ref)) > 0
    for sizes in ([1000], [65, 64, 1], list(rng.integers(1, 700, 20))):
        assert np.array_equal(run(sizes), ref)
    assert np.array_equal(run([128]), ref)


def test_strings_put_to_rest_and_woken_again_stay_block_size_invariant():
    # a note decays below -90 dB (the string is reset and skipped), then the string is bowed again
    msgs = [(0, on(62)), (4800, off(62)), (60000, on(62, 100)), (66000, off(62))]
    total = 70000

    def run(sizes):
        st = MidiStream(FS, oversample=2, plan={0: "violin"}, body=False)
        rest_seen = False
        out, pos, k = [], 0, 0
        while pos < total:
            n = min(sizes[k % len(sizes)], total - pos)
            k += 1
            out.append(st.process(n, [(t - pos, m) for t, m in msgs if pos <= t < pos + n]))
            pos += n
            d = st.performer.ch[0].pool.strings[1]
            rest_seen |= 5000 < pos < 60000 and not d.active
        return np.concatenate(out), rest_seen

    ref, rest = run([4096])
    assert rest
    for sizes in ([1000], [777, 129, 3]):
        y, _ = run(sizes)
        assert np.array_equal(y, ref)


def test_render_midi_does_not_depend_on_its_block(tmp_path):
    tr = [(0, prog(40)), (0, on(62)), (200, cc(2, 90)), (200, off(62))]
    p = midi_file(tmp_path / "b.mid", [tr])
    a = render_midi(p, tail=0.2, block=1024)
    b = render_midi(p, tail=0.2, block=333)
    assert np.array_equal(a.samples, b.samples)
    # event times go from engine time to samples per processed piece: equal to rounding
    for x, y in zip(a.notes, b.notes):
        assert x.keys() == y.keys()
        for k in x:
            if isinstance(x[k], float):
                assert x[k] == pytest.approx(y[k], rel=1e-9, abs=1e-12)
            else:
                assert x[k] == y[k]


def test_callback_shape_and_mono_fold():
    st = MidiStream(FS, oversample=2, plan={0: "violin"})
    st.send(on(62), 10)
    buf = np.zeros((256, 1))
    st.callback(buf, 256, None, None)
    st2 = MidiStream(FS, oversample=2, plan={0: "violin"})
    y = st2.process(256, [(10, on(62))])
    assert np.array_equal(buf[:, 0], 0.5 * (y[:, 0] + y[:, 1]))


# ---------------------------------------------------------------------------
# analysis, maps, the bowing curve
# ---------------------------------------------------------------------------
def test_analyse_note_on_synthetic_release_trains():
    f = 200.0
    s = np.arange(200) / (f * 2 ** (-5 / 1200))            # 5 cents flat Helmholtz
    a = analyse_note(s, 0.0, 1.0, f)
    assert a["regime"] == "helmholtz" and a["cents"] == pytest.approx(5.0, abs=1e-9)
    two = np.sort(np.concatenate((s, s + 0.3 / f)))        # two releases per period
    assert analyse_note(two, 0.0, 1.0, f)["regime"] == "multi_slip"
    rnd = np.cumsum(np.random.default_rng(0).uniform(0.2, 1.5, 300)) / f
    assert analyse_note(rnd, 0.0, 1.0, f)["regime"] == "raucous"
    assert analyse_note(np.array([0.1, 0.2]), 0.0, 1.0, f)["regime"] == "no_stick"
    # a bend of +1 semitone at 0.5 s: the nominal period follows it
    f2 = f * 2 ** (1 / 12)
    s1 = np.arange(100) / (f * 2 ** (-5 / 1200))
    s2 = s1[-1] + np.arange(1, 120) / (f2 * 2 ** (-5 / 1200))
    bent = analyse_note(np.concatenate((s1, s2)), 0.0, 1.2, f, bend_changes=[(s1[-1], 1.0)])
    assert bent["regime"] == "helmholtz" and bent["cents"] == pytest.approx(5.0, abs=1e-6)


def test_controller_maps(tmp_path):
    assert load_map("stk")["bow_velocity"] == "pressure" and load_map(None)["bow_velocity"] == "cc2"
    m = tmp_path / "m.toml"
    m.write_text('[map]\nbow_velocity = "cc11"\n')
    assert load_map(m)["bow_velocity"] == "cc11"
    m.write_text('[map]\nbow_velocity = "cc4"\n')
    with pytest.raises(InputFileError, match="two roles"):
        load_map(m)
    m.write_text('[map]\nbow_speed = "cc4"\n')
    with pytest.raises(InputFileError, match="unknown role"):
        load_map(m)
    assert dynamic_factor(1) == pytest.approx(0.5, rel=0.02) and dynamic_factor(127) == 2.0


def test_stk_map_aftertouch_drives_the_bow(tmp_path):
    tr = [(0, prog(40)), (0, mido.Message("aftertouch", value=40)), (0, on(62)),
          (480, mido.Message("aftertouch", value=70)), (480, off(62))]
    r = render_midi(midi_file(tmp_path / "stk.mid", [tr]), cmap="stk", tail=0.2)
    y = r.samples[:, 0]
    a = np.sqrt(np.mean(y[int(0.25 * FS):int(0.48 * FS)] ** 2))
    b = np.sqrt(np.mean(y[int(0.75 * FS):int(0.98 * FS)] ** 2))
    assert LEVEL_STEP[0] < b / a < LEVEL_STEP[1], b / a      # as CC2 does


# ---------------------------------------------------------------------------
# the command line
# ---------------------------------------------------------------------------
def test_cli_writes_stereo_24_bit_next_to_the_input_with_sidecar_and_report(tmp_path, capsys):
    tr = [(0, prog(40)), (0, on(62)), (240, off(62)), (0, on(36, ch=9)), (10, off(36, ch=9))]
    p = midi_file(tmp_path / "song.mid", [tr])
    rc, out, err = run_cli(["midi", str(p), "--report", str(tmp_path / "r.json"), "--tail", "0.3"], capsys)
    assert rc == 0 and "wrote" in out and "percussion" in err
    y, fs = sf.read(tmp_path / "song.wav")
    info = sf.info(tmp_path / "song.wav")
    assert fs == FS and y.shape[1] == 2 and info.subtype == "PCM_24"
    side = json.loads((tmp_path / "song.wav.json").read_text())
    assert side["notes"][0]["key"] == 62 and side["peak_dbfs"] == pytest.approx(-1.0, abs=1e-6)
    assert json.loads((tmp_path / "r.json").read_text())["notes"][0]["string"] == "D4"
    rc, _, err = run_cli(["midi", str(p)], capsys)                   # no overwrite without -f
    assert rc == 2 and "exists" in err and err.count("\n") == 1
    rc, _, _ = run_cli(["midi", str(p), "-f", "--mono", "-q", "--tail", "0.1"], capsys)
    assert rc == 0 and sf.read(tmp_path / "song.wav")[0].ndim == 1


def test_cli_missing_file_and_bad_map(tmp_path, capsys):
    rc, _, err = run_cli(["midi", str(tmp_path / "nope.mid")], capsys)
    assert rc == 2 and "nope.mid" in err and err.count("\n") == 1
    p = midi_file(tmp_path / "x.mid", [[(0, on(62)), (100, off(62))]])
    (tmp_path / "m.toml").write_text("[map\n")
    rc, _, err = run_cli(["midi", str(p), "--map", str(tmp_path / "m.toml")], capsys)
    assert rc == 2 and "m.toml" in err and not (tmp_path / "x.wav").exists()


def test_cc68_legato_slurs_without_overlap_and_cc123_cc120_cc121(tmp_path):
    tr = [(0, prog(40)), (0, cc(68, 127)),
          (0, on(62)), (240, off(62)), (10, on(64)), (230, off(64)),     # CC68: slurred across a gap
          (0, cc(68, 0)), (100, on(65)),
          (240, cc(123, 0)),                                            # all notes off: released
          (100, on(67)), (100, cc(120, 0)),                             # all sound off
          (100, cc(2, 90)), (0, cc(121, 0)), (0, on(69)), (240, off(69))]
    r = render_midi(midi_file(tmp_path / "cc.mid", [tr]), tail=0.3)
    n = {x["key"]: x for x in r.notes}
    assert n[64]["slurred"] and n[64]["direction"] == n[62]["direction"]
    assert not n[65]["slurred"]
    assert n[65]["release_s"] == pytest.approx((240 + 10 + 230 + 100 + 240) / 960, abs=1e-9)
    assert n[67]["release_s"] == pytest.approx((820 + 100 + 100) / 960, abs=1e-9)
    # CC121 reset the bow controllers: the last note uses the bowing model's speed again
    assert n[69]["bow_velocity_m_s"] == pytest.approx(0.2 * dynamic_factor(80), rel=1e-12)


def test_force_ramp_shows_hysteresis(tmp_path):
    # constant bow speed, the force (CC16) ramped up and down: Helmholtz motion starts at a
    # higher force than the one where it ends
    ev = [(0, prog(40)), (0, cc(2, 64)), (0, cc(16, 2)), (0, on(62))]
    steps = 100
    for k in range(1, 2 * steps + 1):
        v = 2 + 125 * (k / steps if k <= steps else 2 - k / steps)
        ev.append((24, cc(16, round(v))))
    ev.append((24, off(62)))
    n = render_midi(midi_file(tmp_path / "ramp.mid", [ev]), tail=0.2).notes[0]
    assert n["helmholtz_force_start"] > 2.0 * n["helmholtz_force_end"]
    assert n["bow_force_max_N"] == pytest.approx(2 * 0.7, rel=1e-12)        # 2x violin_d's 0.7 N
    assert n["bow_force_min_N"] == pytest.approx(2 * 2 / 127 * 0.7, rel=1e-12)


def test_interrupt_leaves_no_file(tmp_path, capsys, monkeypatch):
    p = midi_file(tmp_path / "i.mid", [[(0, on(62)), (480, off(62))]])

    def interrupted(*a, **k):
        raise KeyboardInterrupt
    monkeypatch.setattr(MidiStream, "process", interrupted)
    rc, _, err = run_cli(["midi", str(p)], capsys)
    assert rc == 130 and "interrupted" in err
    assert sorted(q.name for q in tmp_path.iterdir()) == ["i.mid"]


@pytest.mark.parametrize("program, key", [(42, 36), (43, 28), (41, 48)])
def test_low_open_strings_speak_in_helmholtz_motion(tmp_path, program, key):
    # cello C2, bass E1, viola C3 from the bowing model: the 20-period bow ramp (at most 0.3 s)
    p = midi_file(tmp_path / "low.mid", [[(0, prog(program)), (0, on(key, 80)), (960, off(key))]])
    n = render_midi(p, tail=0.1).notes[0]
    assert n["regime"] == "helmholtz" and 0 < n["cents"] < 5 and n["attack_s"] < 0.2


def test_a_string_is_stolen_when_no_free_string_holds_the_note(tmp_path):
    # G3, A3, B3 struck together: only the violin's G string holds them; each new note steals it
    tr = [(0, prog(40)), (0, on(55)), (0, on(57)), (0, on(59)), (480, off(55)), (0, off(57)), (0, off(59))]
    v = render_midi(midi_file(tmp_path / "steal.mid", [tr]), tail=0.1).notes
    assert [n["string"] for n in v] == ["G3"] * 3
    assert v[0]["bow_end_s"] == v[1]["bow_end_s"] == 0.0 and v[2]["bow_end_s"] == 0.5
    assert v[2]["regime"] == "helmholtz"


def test_44100_hz_and_dithered_16_bit_stereo(tmp_path, capsys):
    p = midi_file(tmp_path / "s.mid", [[(0, prog(40)), (0, on(62)), (240, off(62))]])
    rc, _, _ = run_cli(["midi", str(p), "--fs", "44100", "--subtype", "PCM_16", "--tail", "0.1", "-q"], capsys)
    y, fs = sf.read(tmp_path / "s.wav", dtype="int16")
    assert rc == 0 and fs == 44100 and y.shape == (round(0.35 * 44100), 2)
    assert sf.info(tmp_path / "s.wav").subtype == "PCM_16"


# -- the strings on one VoiceBank ------------------------------------------------------------
def test_bank_performance_is_the_per_string_path():
    """render_midi (fit_table=False) equals the one-Voice-per-string performer: pinned with
    that path (commit 4cea82c's stream and voicepool, the kernels of the day) as a sha256, and
    re-pinned since only with the renders of tests/test_render_pinned.py (issue 11's loss
    filters, delays, reconstruction rounding, recorded jumps; the band-limited default of item
    3 pinned beside the point values); the bank and stream code the equality was shown for
    are unchanged since, and tests/test_voicebank.py checks bank = lone voices bit for bit.
    The pins are fingerprints now, compared to 1e-8 of the peak (tests/pins.py: numpy's SIMD
    paths differ between CPUs in the last bits)."""
    from pins import MIDI_DIR, MIDI_FILES, assert_pinned, load_pins, render_pin
    pins = load_pins()
    for name in MIDI_FILES:
        if not (MIDI_DIR / name).exists():
            pytest.skip("examples/midi not generated (python3 examples/midi/make_examples.py)")
        for key in ("midi/" + name, "midi/" + name + "/bandlimited"):
            assert_pinned(render_pin(key), key, pins)


def test_fit_table_notes_on_fresh_strings_match_refits_at_once(tmp_path):
    """Each string's table holds its semitones fitted as a fresh fit would be: notes that
    start on resting strings (no slides, bends or vibrato) are bit-identical either way."""
    tr = [(0, prog(40)), (0, on(55)), (0, on(64)), (0, on(71)), (0, on(81)), (2400, off(55)),
          (0, off(64)), (0, off(71)), (0, off(81))]
    p = midi_file(tmp_path / "fresh.mid", [tr])
    a = render_midi(p, tail=0.5)
    b = render_midi(p, tail=0.5, fit_table=True)
    assert len({n["string"] for n in a.notes}) == 4
    assert np.array_equal(a.samples, b.samples)


def test_a_bank_grown_by_an_instrument_keeps_the_sounding_strings_bit_for_bit():
    def run(cello):
        perf = Performer(2 * FS, plan={0: "violin"}, fit_table=False)
        perf.push(0, on(62))
        perf.push(0, on(76))
        if cello:                                      # a new channel mid-performance: 4 more voices
            perf.push(5000, prog(42, ch=1))
            perf.push(5000, on(48, ch=1))
        y = np.concatenate([perf.block(n) for n in (3000, 4000, 5000)], axis=1)
        return y, perf
    a, pa = run(False)
    b, pb = run(True)
    assert len(pa.bank) == 4 and len(pb.bank) == 8
    assert pb.bank.buf.shape[2] == pa.bank.buf.shape[2]             # one ring length
    assert np.array_equal(a[0:2], b[0:2])                            # the violin bus
    assert np.max(np.abs(b[2:4])) > 0 and not np.any(a[2:4])         # the cello bus
