"""``bowsynth render`` stays bit-identical through the driver refactor (issue 8).

The sha256 of the float64 samples were recorded with the code before the
render loop moved out of ``audio.render_full`` (commit 512a483) and must not
change: a vibrato + glissando, the rom, a paper preset, a cello with the body
filter and the friction output, and a FLOAT WAV read back.

Re-pinned once, on purpose, when the render's filters moved from scipy.signal
to bowsynth.dsp (issue 10: scipy.signal took 0.7-0.9 s of every start): the
samples then changed by at most 1.1e-12 of their peak (exact cases) and
8.5e-11 (rom), rounding in the filter designs and the decimator's polyphase sums;
``tests/test_dsp.py`` checks each new design and filter against scipy.signal.
Nothing else may move these hashes.
"""
import hashlib

import numpy as np
import pytest
import soundfile as sf

from bowsynth.audio import render, render_full

PINNED = {
    "default": (dict(preset="default", duration=0.3),
                "e5c910266d64361c561d0b28324b394389870a012094d2bca3079d16edafa03c"),
    "vib_gliss": (dict(preset="violin_a", duration=0.4,
                       controls={"pitch": "0:0, 0.1:0, 0.3:2", "vibrato_rate": 6.0,
                                 "vibrato_depth": "0:0, 0.1:20"}),
                  "fd49b4c4fcda724ba11dc7391bc1ebaba9d030addaaa7a669d9ace072beaa5e6"),
    "rom": (dict(preset="default", duration=0.15, model="rom"),
            "28ae6953338bbbd78a291a6f57c724d75371980dc89ce0ea469892e0af71866e"),
    "paper": (dict(preset="paper_linear_vw", duration=0.2, gain=0.0),
              "594ebf564d04263dca28c2cbed27a88d87019b5053e6192f881659f4d2f44daa"),
    "cello_body_friction": (dict(preset="cello_c", duration=0.3, output="friction"),
                            "ef3c0f97da84739ed2ee0afc798de372dc37a4c59b103863f03c25a8d5f7de12"),
}


def _sha(x):
    return hashlib.sha256(np.ascontiguousarray(x, dtype="<f8").tobytes()).hexdigest()


@pytest.mark.parametrize("case", sorted(PINNED))
def test_render_output_is_pinned(case):
    kw, sha = PINNED[case]
    assert _sha(render_full(**kw).samples) == sha


def test_float_wav_holds_the_pinned_samples(tmp_path):
    p = tmp_path / "x.wav"
    y = render("default", 0.3, out=p, subtype="FLOAT")
    assert _sha(y) == PINNED["default"][1]
    back, fs = sf.read(p, dtype="float32")
    assert fs == 48000 and np.array_equal(back, y.astype(np.float32))
