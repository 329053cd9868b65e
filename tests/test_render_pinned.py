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

Re-pinned a second time, on purpose, for a bug fix in the bridge-force read (issue 10,
many voices): ``_kernels.bridge_value`` cached the reconstruction of the next cell before
the filtered cell it reads (i + 3) was computed, so the bridge force used a value left
in the ring buffer one ring length earlier (it depended on the ring size, and a control
change reset the cache: a VoiceBank, which pads every ring to the longest, could not be
bit-identical to lone voices).  The dynamics are untouched (events and contact velocity
bit-identical: pitch, regime and decay unchanged); the bridge force moved by 0.57 % rms
(single samples at the corners up to 11 % of the peak; the difference's spectrum -55 dB
under the signal's) on a steady default note, 1e-6 rms with a vibrato.  The rom and the
friction output are unchanged.  Nothing else may move these hashes.
"""
import hashlib

import numpy as np
import pytest
import soundfile as sf

from bowsynth.audio import render, render_full

PINNED = {
    "default": (dict(preset="default", duration=0.3),
                "55e3bed9c47f17ecfe1300ec88891c92e0426e8bd09596c7a3ec10977d1b3612"),
    "vib_gliss": (dict(preset="violin_a", duration=0.4,
                       controls={"pitch": "0:0, 0.1:0, 0.3:2", "vibrato_rate": 6.0,
                                 "vibrato_depth": "0:0, 0.1:20"}),
                  "08d5e56028b642c6b837981814e22ee219faaf886ae744c73308487a4122f6ae"),
    "rom": (dict(preset="default", duration=0.15, model="rom"),
            "28ae6953338bbbd78a291a6f57c724d75371980dc89ce0ea469892e0af71866e"),
    "paper": (dict(preset="paper_linear_vw", duration=0.2, gain=0.0),
              "fe53e34f5b50ae225bb9fa7ff512cbfd789fe13482d3dcae52d41ecd1916fb80"),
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
