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
friction output are unchanged.

Re-pinned a third time, on purpose, for the exact model's new loss filters (issue 11: each
line's staircase fitted, the short line to its own path's gains, the long line to the round
trip; docs/engine.md).  That is a change of the model, not of rounding: the default note
plays +2.23 cents flat instead of +2.01 (from the audio, `bowsynth analyze`), nearer the
800-mode string over the grid of docs/rom-vs-string.md.  The rom is unchanged (its hash
stands).  (The cello's hash moved once more with the fit's guard against a core of no
weight: an attempt it refuses no longer passes through the core taps' chain of scale
ratios, a rounding-level change of the accepted fit.)  Nothing else may move these hashes.

Issue 11, item 3: the exact model's bridge force is band-limited in the engine and the
render no longer oversamples for anti-aliasing.  The hashes above are kept, for the
render with ``bandlimit=False`` (the point values at the old oversampling: that path is
bit-identical, so the band-limiting moved nothing else); the band-limited renders are
pinned in PINNED_BANDLIMITED (recorded with the commit that made them the default;
``tests/test_bandlimit.py`` checks them against the exact solution band-limited by quadrature).

Re-pinned a fourth time, on purpose, for the exact model's delays (issue 11, item 1: the
paths at the undamped speed, ``_kernels.exact_delays``, instead of the damped modes' w').
A change of the model at O(beta^2): the default note (beta = 0.005) plays +2.09 cents
flat instead of +2.11 (``bowsynth analyze`` of a 3 s render); at beta = 0.03 the grid of
docs/rom-vs-string.md moves by -0.8 cent.  The rom's hash stands.

Re-pinned a fifth time, on purpose, for rounding (issue 11, item 4: the kernel's speed): the
cell reconstruction multiplies by 1/12, 1/6 and 1/3 instead of dividing (the divisions were
on every step's critical path; ``_kernels.recon_cell``, ``cell_integral``).  Renders of 1-2 s
(default, vibrato + glissando, paper, cello, bass; point values and band-limited) moved by
at most 4e-11 of their peak, 1e-13 to 1e-12 for most; the rom's hash stands.

Re-pinned a sixth time, on purpose, for a change of the exact model's lines (issue 11,
item 3: the jumps the bow writes are recorded where it writes them and filtered as jumps,
``_kernels.mark_jump``, ``jump_corrections``, ``recon_cell``; docs/engine.md).  The
default A3 at 48 kHz, band-limited at 1x, has -52.8 dB of non-harmonic energy instead of
-48.3 (``benchmarks/aliasing.py``); the rom's hash stands.

Since 2026-12-17 a pin is a fingerprint compared to 1e-8 of the peak, not a sha256
(tests/pins.py: numpy's SIMD paths differ between CPUs in the last bits, and every
band-limited hash failed on a machine without AVX-512).  Recorded first with 0a6bf86's
code, whose renders the hashes above pinned; a change of the model moves them, rounding does
not.  Re-recorded for the recorded jump's cell keeping the rest's whole parabola (issue 11
item 3, session 12; docs/engine.md, "Mended in session 12"): the default A3 band-limited at
1x has -56.1 dB of non-harmonic energy instead of -52.8.
"""
import numpy as np
import pytest
import soundfile as sf

from bowsynth.audio import render
from pins import BANDLIMITED, RENDERS, assert_pinned, load_pins, render_pin

PINS = load_pins()


@pytest.mark.parametrize("case", sorted(RENDERS))
def test_render_output_is_pinned(case):
    for key in [case] + ([case + "/bandlimited"] if case in BANDLIMITED else []):
        assert_pinned(render_pin(key), key, PINS)


def test_float_wav_holds_the_pinned_samples(tmp_path):
    p = tmp_path / "x.wav"
    y = render("default", 0.3, out=p, subtype="FLOAT")
    assert_pinned(y, "default/bandlimited", PINS)
    back, fs = sf.read(p, dtype="float32")
    assert fs == 48000 and np.array_equal(back, y.astype(np.float32))
