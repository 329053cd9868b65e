"""VoiceBank: many exact voices in one kernel call, bit-identical to lone voices."""
import numpy as np
import pytest

from bowsynth.engine import Voice, VoiceBank
from bowsynth.errors import BowsynthError, ParameterError

VW = {"law": "hyperbolic", "ratio": 0.5, "vc": 0.05}
EX = {"law": "exponential", "ratio": 0.3, "vc": 0.1}
PARAMS = [dict(mu=0.8, v0=0.1, xi=0.2, beta=0.01, friction=VW),
          dict(mu=1.1, v0=-0.08, xi=0.13, beta=0.005, friction=EX),
          dict(mu=0.5, v0=0.12, xi=0.3, beta=0.02, friction="coulomb"),
          dict(mu=0.8, v0=0.1, xi=0.25, beta=0.01, Gamma=1.0, friction=VW)]
DTS = [2 * 220 / 48000, 2 * 330 / 48000, 2 * 110 / 48000, 2 * 440 / 48000]
MAXD = 2 / DTS[2] + 8


def _controls(bank, s, m):
    c = bank.constant_controls(m)
    t = np.arange(s, s + m)
    c[0, 0] *= 1 + 0.2 * np.sin(t / 700)                        # bow velocity swell
    c[1, 3] *= 2.0 ** (15 * np.sin(2 * np.pi * t / 8000) / 1200)  # vibrato
    c[2, 1] = np.where(t > 3000, 0.0, c[2, 1])                   # bow lifted
    return c


@pytest.mark.parametrize("block", [1, 97, 4096])
def test_bank_equals_lone_voices(block):
    bank = VoiceBank(PARAMS, dt=DTS, max_delay=MAXD)
    lone = [Voice("exact", p, dt=d, max_delay=MAXD) for p, d in zip(PARAMS, DTS)]
    n = 6000 if block > 1 else 1500
    n_events = 0
    for s in range(0, n, block):
        m = min(block, n - s)
        c = _controls(bank, s, m)
        out = bank.process(m, c)
        for v, voice in enumerate(lone):
            o, ev = voice.process(m, c[v])
            assert np.array_equal(o, out[v])
            assert np.array_equal(ev["time"], bank.events(v)["time"])
            n_events += ev.size
    assert n_events > 20
    for v, voice in enumerate(lone):                       # the per-voice state views agree
        st = bank.voices[v].get_state()
        assert np.array_equal(st["xf"], voice.get_state()["xf"])


def test_inactive_voices_keep_their_state():
    bank = VoiceBank(PARAMS[:2], dt=DTS[:2], max_delay=MAXD)
    c = bank.constant_controls(512)
    bank.process(512, c)
    frozen = bank.voices[1].get_state()
    out = bank.process(512, c, active=np.array([True, False]))
    assert not out[1].any()
    after = bank.voices[1].get_state()
    assert all(np.array_equal(frozen[k], after[k]) for k in frozen)


def test_bank_errors_name_the_voice():
    bank = VoiceBank(PARAMS[:2], dt=DTS[:2], max_delay=MAXD)
    c = bank.constant_controls(64)
    c[1, 2] = 0.001                                        # bow at the bridge: delay too short
    with pytest.raises(BowsynthError, match="voice 1"):
        bank.process(64, c)
    with pytest.raises(ParameterError, match="shape"):
        bank.process(64, c[:, :, :10])
    with pytest.raises(ParameterError):
        VoiceBank([], dt=0.01)
