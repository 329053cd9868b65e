"""Mutations of presets and control files, and the one check every mutant must pass:
a BowsynthError or a result, never another exception (shared by tests/test_properties.py
and benchmarks/fuzz.py)."""
from __future__ import annotations

import random
import re
import warnings
from pathlib import Path

import numpy as np

from bowsynth.audio import render_full
from bowsynth.controls import load_control_file
from bowsynth.errors import BowsynthError
from bowsynth.presets import load_preset

ROOT = Path(__file__).resolve().parent.parent
PRESETS = sorted((ROOT / "presets").glob("*.toml"))

#: values a hostile file may hold where a number is expected (TOML and JSON spellings)
TOML_VALUES = ["1" + "0" * 400, "1" * 5001, "-1", "0", "-0.0", "1e-308", "5e-324", "1e308",
               "nan", "inf", "-inf", '"x"', '""', "[]", "[1, 2]", "[" * 60 + "]" * 60,
               "{ a = 1 }", "true", '"' + "x" * 300 + '"', "0x10", "1979-05-27", "1_000",
               '"0:0, 1:0.1 exp"', '"0:1, 0:2, 0:3"', '[[0, 1], [1, 2, "step"]]', "0.5", "3.0",
               "1e-200", "-1e-200", "0.999999", "1e6", "[[0, 0.1], [0.001, -0.1], [0.002, 0.1]]"]
JSON_VALUES = ["1" + "0" * 400, "1e400", "-1e400", "NaN", "Infinity", "-1", "0", "1e-308", "null",
               '"x"', '"0:0, 1:1"', '"0:1e400"', "[]", "[[0, 1], [1]]", "[" * 60 + "]" * 60,
               '{"a": 1}', "true", '"' + "y" * 300 + '"', "0.5", "3.0", '[[0, 0.1], [1, 0.2, "exp"]]']

CONTROL_TOML = """duration = 0.5
[controls]
v0 = "0:0, 0.05:0.15, 0.4:0.15, 0.45:0"
force = [[0, 0.8], [0.4, 0.8], [0.41, 0.0]]
position = 0.12
pitch = "0:0, 0.2:0, 0.3:2 exp, 0.5:2"
vibrato_rate = 5.5
vibrato_depth = "0:0, 0.1:15"
"""
CONTROL_JSON = """{"duration": 0.5, "controls": {"v0": "0:0, 0.05:0.15", "force": [[0, 0.8], [0.4, 0.8, "step"]],
 "position": 0.12, "pitch": 0, "vibrato_rate": 5.5, "vibrato_depth": [[0, 0], [0.1, 15]]}}
"""

_ASSIGN = re.compile(r"^(\s*[A-Za-z_\"][^=\n]*=\s*)(.+?)(\s*(#.*)?)$")
_JSON_VALUE = re.compile(r"(:\s*)([^,{}\[\]]+|\[[^\[\]]*\]|\"[^\"]*\")")


def mutate_structure(text: str, rng: random.Random, json: bool = False) -> str:
    """One to three edits of a TOML or JSON text that keep most of its structure."""
    lines = text.split("\n")
    values = JSON_VALUES if json else TOML_VALUES
    for _ in range(rng.randint(1, 3)):
        op = rng.randrange(7)
        i = rng.randrange(len(lines))
        if op <= 2:                                  # a value replaced
            if json:
                ms = list(_JSON_VALUE.finditer(lines[i]))
                if ms:
                    m = rng.choice(ms)
                    lines[i] = lines[i][:m.start(2)] + rng.choice(values) + lines[i][m.end(2):]
            else:
                m = _ASSIGN.match(lines[i])
                if m:
                    lines[i] = m.group(1) + rng.choice(values) + (m.group(3) or "")
        elif op == 3:
            del lines[i]
            lines = lines or [""]
        elif op == 4:
            lines.insert(i, lines[rng.randrange(len(lines))])
        elif op == 5:                                # a key renamed or a table name changed
            lines[i] = re.sub(r"[A-Za-z_]+", lambda m: m.group(0)[::-1] if rng.random() < 0.5
                              else m.group(0) + "_x", lines[i], count=1)
        else:
            lines.insert(i, ("\"k\": 1," if json else "k = " + rng.choice(values)))
    return "\n".join(lines)


def mutate_bytes(data: bytes, rng: random.Random) -> bytes:
    """Byte-level damage: flipped bits, inserted and deleted runs, another encoding, a cut."""
    b = bytearray(data)
    op = rng.randrange(6)
    if op == 0:
        for _ in range(rng.randint(1, 8)):
            if b:
                b[rng.randrange(len(b))] ^= 1 << rng.randrange(8)
    elif op == 1:
        at = rng.randrange(len(b) + 1)
        b[at:at] = bytes(rng.randrange(256) for _ in range(rng.randint(1, 16)))
    elif op == 2 and b:
        at = rng.randrange(len(b))
        del b[at:at + rng.randint(1, 64)]
    elif op == 3:
        return data.decode("utf-8", "replace").encode(rng.choice(["utf-16", "utf-32", "latin-1"]),
                                                      "replace")
    elif op == 4:
        return bytes(b[:rng.randrange(len(b) + 1)])
    else:
        b = b.replace(b"\n", b"\r", rng.randint(1, 4))
    return bytes(b)


def check_preset_file(path: Path, render_s: float = 0.002) -> str:
    """'ok', 'load-error' or 'render-error' (a BowsynthError); anything else raises."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            pre = load_preset(str(path))
        except BowsynthError:
            return "load-error"
        try:
            y = render_full(pre, render_s).samples
        except BowsynthError:
            return "render-error"
    assert np.all(np.isfinite(y))
    return "ok"


def check_control_file(path: Path, render_s: float = 0.002) -> str:
    """'ok', 'load-error' or 'render-error' (a BowsynthError); anything else raises."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            load_control_file(path)
        except BowsynthError:
            return "load-error"
        try:
            y = render_full("default", render_s, control_file=path).samples
        except BowsynthError:
            return "render-error"
    assert np.all(np.isfinite(y))
    return "ok"


def midi_seed_file() -> bytes:
    """A small type-1 file with what real files hold: two tracks, a tempo change on the
    second, program changes, CC7/10/64/2, pitch bend, sysex, a text meta event, a chord."""
    import io

    import mido
    mid = mido.MidiFile(type=1, ticks_per_beat=96)
    t0, t1 = mido.MidiTrack(), mido.MidiTrack()
    mid.tracks += [t0, t1]
    t0.append(mido.MetaMessage("set_tempo", tempo=500000, time=0))
    t0.append(mido.MetaMessage("text", text="fuzz", time=0))
    t1.append(mido.Message("program_change", channel=0, program=40, time=0))
    t1.append(mido.Message("sysex", data=[0x7E, 0x7F, 0x09, 0x01], time=0))
    t1.append(mido.Message("control_change", channel=0, control=7, value=100, time=0))
    t1.append(mido.Message("control_change", channel=0, control=10, value=40, time=0))
    t1.append(mido.Message("note_on", channel=0, note=69, velocity=80, time=0))
    t1.append(mido.Message("note_on", channel=0, note=76, velocity=70, time=0))
    t1.append(mido.Message("control_change", channel=0, control=2, value=90, time=12))
    t1.append(mido.Message("pitchwheel", channel=0, pitch=2000, time=12))
    t1.append(mido.MetaMessage("set_tempo", tempo=400000, time=0))
    t1.append(mido.Message("control_change", channel=0, control=64, value=127, time=0))
    t1.append(mido.Message("note_off", channel=0, note=69, velocity=0, time=12))
    t1.append(mido.Message("note_on", channel=9, note=38, velocity=100, time=0))
    t1.append(mido.Message("note_off", channel=0, note=76, velocity=0, time=12))
    t1.append(mido.Message("control_change", channel=0, control=64, value=0, time=0))
    buf = io.BytesIO()
    mid.save(file=buf)
    return buf.getvalue()


#: a mutant whose notes reach past this (a delta time mutated into hours) is a legitimately
#: long performance (rendered at a few times real time, with progress): read, not rendered
LONGEST_MUTANT_S = 120.0


def check_midi_file(path: Path, tail: float = 0.05) -> str:
    """'ok', 'error' (a BowsynthError) or 'long' (read, too long to render here: see
    LONGEST_MUTANT_S) for bowsynth.render_midi on ``path``; anything else raises.  The tail
    is short so that a mutant stays cheap."""
    from bowsynth.midi import plan_instruments, read_midi, render_midi, sounding_end
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            score = read_midi(path)
            if sounding_end(score, plan_instruments(score, None)[1]) > LONGEST_MUTANT_S * score.fs:
                return "long"
            r = render_midi(path, tail=tail)
        except BowsynthError:
            return "error"
    assert np.all(np.isfinite(r.samples))
    return "ok"
