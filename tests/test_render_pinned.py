"""``bowsynth render`` stays bit-identical through the driver refactor (issue 8).

The sha256 of the float64 samples were recorded with the code before the
render loop moved out of ``audio.render_full`` (commit 512a483) and must not
change: a vibrato + glissando, the rom, a paper preset, a cello with the body
filter and the friction output, and a FLOAT WAV read back.
"""
import hashlib

import numpy as np
import pytest
import soundfile as sf

from bowsynth.audio import render, render_full

PINNED = {
    "default": (dict(preset="default", duration=0.3),
                "db9b9aa8c0c315ef619d75c4c836ac2e8bf82306f733cf1430d2747578c0ffaa"),
    "vib_gliss": (dict(preset="violin_a", duration=0.4,
                       controls={"pitch": "0:0, 0.1:0, 0.3:2", "vibrato_rate": 6.0,
                                 "vibrato_depth": "0:0, 0.1:20"}),
                  "5d09ee8fddb7f2397d4c64821921f99fc8b2f6f2bfb0a25bfa88347b6370d671"),
    "rom": (dict(preset="default", duration=0.15, model="rom"),
            "5b360dfbe5e9cba4e427ea26a61af998e86d06d6a16b8662c4be50fb4bc6ac0a"),
    "paper": (dict(preset="paper_linear_vw", duration=0.2, gain=0.0),
              "315549adaf57838346904b43a3381ec30b0a0119c6de624f1c46519351954227"),
    "cello_body_friction": (dict(preset="cello_c", duration=0.3, output="friction"),
                            "4082992b51097ba570f506b2c8777c222cf67c47cc0a8bda750e1662d4b46d57"),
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
