"""VoiceBank: many voices (exact and rom mixed) in one kernel call, bit-identical to lone voices; its fit
tables and refit budget (deterministic, block-size invariant, passive entries, accuracy)."""
import numpy as np
import pytest

from bowsynth import _kernels as K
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
NO_TABLE = dict(fit_slots=0, prefit=(), refits=None)      # every voice as a lone Voice


def _controls(bank, s, m):
    c = bank.constant_controls(m)
    t = np.arange(s, s + m)
    c[0, 0] *= 1 + 0.2 * np.sin(t / 700)                        # bow velocity swell
    c[1, 3] *= 2.0 ** (15 * np.sin(2 * np.pi * t / 8000) / 1200)  # vibrato
    c[2, 1] = np.where(t > 3000, 0.0, c[2, 1])                   # bow lifted
    return c


@pytest.mark.parametrize("block", [1, 97, 4096])
def test_bank_equals_lone_voices(block):
    bank = VoiceBank(PARAMS, dt=DTS, max_delay=MAXD, **NO_TABLE)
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


# -- the fit table and the refit budget ------------------------------------------------------
TABLE = dict(fit_slots=4, refits=1, window=64)    # a budget that binds: 1 fresh fit per 64 samples


def _moving_controls(bank, s, m):
    """Vibrato on every voice, a glide on voice 0, a bow-position sweep on voice 2."""
    c = bank.constant_controls(m)
    t = np.arange(s, s + m)
    for v in range(len(bank)):
        c[v, 3] *= 2.0 ** ((20 + 5 * v) * np.sin(2 * np.pi * t / (3000 + 500 * v)) / 1200)
    c[0, 3] *= 2.0 ** (np.minimum(t, 4000) / 4000 * 3 / 12)
    c[2, 2] = 0.3 - 0.1 * np.minimum(t, 5000) / 5000
    return c


def _run_bank(block, n=9000, **kw):
    bank = VoiceBank(PARAMS, dt=DTS, max_delay=MAXD, **(TABLE | kw))
    out = []
    for s in range(0, n, block):
        m = min(block, n - s)
        out.append(bank.process(m, _moving_controls(bank, s, m)).copy())
    return np.concatenate(out, axis=2), bank


def test_fit_table_is_block_size_invariant_and_deterministic():
    ref, bank = _run_bank(4096)
    assert np.all(np.isfinite(ref)) and np.abs(ref[:, 2]).max() > 0.1
    nfix = int(bank.xi[0, K.XI_FFIX])
    assert nfix == 5 and np.count_nonzero(bank.fkey[:, nfix:, 2]) > 0    # fresh fits were made
    for block in (1, 97, 256):
        out, _ = _run_bank(block, n=9000 if block > 1 else 3000)
        assert np.array_equal(out, ref[:, :, :out.shape[2]])
    again, _ = _run_bank(4096)
    assert np.array_equal(again, ref)


def test_fit_table_entries_are_passive_with_dc_gain_one():
    _, bank = _run_bank(4096)
    th = np.linspace(0.0, np.pi, 4001)
    n_checked = 0
    for v in range(len(bank)):
        for e in range(bank.fkey.shape[1]):
            if bank.fkey[v, e, 2] == 0.0:
                continue
            taps, fi = bank.ftab[v, e], bank.fint[v, e]
            for q in range(2):
                g = np.array([K.line_gain(taps, q, fi[q], fi[3 + q], x) for x in th])
                assert abs(g[0] - 1.0) < 1e-12
                assert g.max() <= 1.0 + 1e-9 and g.min() >= -1.0 - 1e-9
            n_checked += 1
    assert n_checked > 20


def test_budget_none_and_no_table_equal_lone_voices_under_moving_controls():
    out, _ = _run_bank(256, n=4000, **NO_TABLE)
    lone = [Voice("exact", p, dt=d, max_delay=MAXD) for p, d in zip(PARAMS, DTS)]
    bank = VoiceBank(PARAMS, dt=DTS, max_delay=MAXD, **NO_TABLE)
    for s in range(0, 4000, 256):
        m = min(256, 4000 - s)
        c = _moving_controls(bank, s, m)
        for v, voice in enumerate(lone):
            o, _ = voice.process(m, c[v])
            assert np.array_equal(o, out[v, :, s:s + m])


def _pitch_and_decay(out, ev_times, dt, n_bow, om):
    """Mean period (time units) of the last 40 slips while bowed, and the free decay rate
    (per time unit) of harmonics 1-3 of the bridge force after the bow lifts."""
    slips = np.asarray(ev_times)
    slips = slips[slips < n_bow * dt][-41:]
    period = (slips[-1] - slips[0]) / 40
    x = out[2, n_bow:]
    p = 2.0 / (om * dt)                       # samples per period of the free string
    w = int(round(8 * p))
    rates = []
    for k in (1, 2, 3):
        amps = []
        for start in range(int(2 * p), x.size - w, w):
            t = np.arange(start, start + w)
            amps.append(abs(np.dot(x[start:start + w], np.exp(-2j * np.pi * k * t / p))))
        tt = (np.arange(len(amps)) * w) * dt
        rates.append(-np.polyfit(tt, np.log(amps), 1)[0])
    return period, np.array(rates)


def test_a_table_filter_within_tolerance_keeps_pitch_and_decay():
    """A voice 10 cents off its table entry (0.58 % in dt, inside the 1 % tolerance) against
    a lone voice fitted at its own step: pitch within 0.05 cent, decay rates within 1 %."""
    p = PARAMS[0]
    dt = DTS[0] * 2.0 ** (10 / 1200)
    n_bow, n = 30000, 60000
    bank = VoiceBank([p], dt=[dt], max_delay=MAXD, fit_slots=0, prefit=(-10.0,), refits=0)
    lone = Voice("exact", p, dt=dt, max_delay=MAXD)
    c = bank.constant_controls(n)
    c[0, 1, n_bow:] = 0.0
    c[0, 0, n_bow:] = 0.0
    out_b = bank.process(n, c).copy()
    assert bank.fkey[0, 0, 2] == bank.xf[0, K.XF_LDT] != dt            # served by the entry
    ev_b = bank.events(0)
    out_l, ev_l = lone.process(n, c[0])
    om = np.sqrt(1 - p["beta"] ** 2)
    per_b, dec_b = _pitch_and_decay(out_b[0], ev_b["time"][ev_b["kind"] == "slip"], dt, n_bow, om)
    per_l, dec_l = _pitch_and_decay(out_l, ev_l["time"][ev_l["kind"] == "slip"], dt, n_bow, om)
    assert abs(1200 * np.log2(per_b / per_l)) < 0.05
    assert np.all(np.abs(dec_b / dec_l - 1) < 0.01)


# -- exact and rom voices in one bank -------------------------------------------------------
# (model, params, dt, harmonics, substeps): rom with all its modes, without them (the
# manifold's bridge force), a Kirchhoff-Carrier rom with fewer modes and more substeps
MIXED = [("exact", PARAMS[0], DTS[0], None, 2),
         ("rom", dict(PARAMS[1], mu=0.2), DTS[1], None, 2),
         ("exact", PARAMS[3], DTS[3], None, 2),
         ("rom", dict(PARAMS[0], mu=0.3, xi=0.25), DTS[3], 0, 2),
         ("rom", dict(PARAMS[3], mu=0.3), DTS[0], 12, 3),
         ("rom", dict(PARAMS[2], mu=0.2), DTS[3], None, 2)]


def _mixed_bank(entries=MIXED, **kw):
    m, p, d, h, sb = zip(*entries)
    return VoiceBank(list(p), dt=list(d), model=list(m), harmonics=list(h), substeps=list(sb),
                     max_delay=MAXD, **(NO_TABLE | kw))


def _lone(entries=MIXED):
    return [Voice(m, p, dt=d, max_delay=MAXD, harmonics=h, substeps=sb) for m, p, d, h, sb in entries]


def _run(bank, n, block, controls=_controls):
    outs, evs = [], [[] for _ in range(len(bank))]
    for s in range(0, n, block):
        m = min(block, n - s)
        outs.append(bank.process(m, controls(bank, s, m)).copy())
        for v in range(len(bank)):
            evs[v].append(bank.events(v))
    return np.concatenate(outs, axis=2), [np.concatenate(e) for e in evs]


@pytest.mark.parametrize("block", [1, 64, 257, 3000])
def test_mixed_bank_equals_lone_voices_for_any_block_size(block):
    """Every voice of a mixed bank, cut into blocks of 1, 64, 257 or 3000 samples, is bit
    for bit a lone Voice of its model run in one block (events and state included)."""
    n = 3000 if block > 1 else 1500
    bank = _mixed_bank()
    assert bank.models == ("exact", "rom", "exact", "rom", "rom", "rom")
    assert list(bank.row) == [0, 0, 1, 1, 2, 3]
    assert list(np.diff(bank.rom_moff))[1:3] == [0, 12]                  # modes per rom voice
    out, evs = _run(bank, n, block)
    c = _controls(bank, 0, n)
    for v, voice in enumerate(_lone()):
        o, ev = voice.process(n, c[v])
        assert np.array_equal(o, out[v]), v
        assert np.array_equal(ev, evs[v]), v
        st, lone_st = bank.voices[v].get_state(), voice.get_state()
        assert all(np.array_equal(st[k], lone_st[k]) for k in lone_st if k not in ("ftab", "fkey", "fint"))
        assert bank.times()[v] == voice.time
    assert np.all(np.isfinite(out)) and np.abs(out[:, 2]).max(axis=1).min() > 0.05
    if n == 3000:                                    # every voice bowed into stick-slip
        assert min(e.size for e in evs) >= 1 and sum(e.size for e in evs) > 100


def _moving_by_entry(ids):
    """Controls keyed by each voice's entry of MIXED (not its place in the bank): vibrato
    on every voice, a glide of 3 semitones on entry 0."""
    def controls(bank, s, m):
        c = bank.constant_controls(m)
        t = np.arange(s, s + m)
        for v, j in enumerate(ids):
            c[v, 3] *= 2.0 ** ((20 + 5 * j) * np.sin(2 * np.pi * t / (3000 + 500 * j)) / 1200)
        c[0, 3] *= 2.0 ** (np.minimum(t, 3000) / 3000 * 3 / 12)
        return c
    return controls


def test_rom_voices_leave_the_exact_voices_budget_alone():
    """With a refit budget that binds, the exact voices of a mixed bank equal those of a
    bank of the same exact voices alone, and the rom voices equal lone rom voices."""
    rows = [v for v, e in enumerate(MIXED) if e[0] == "exact"]
    bank = _mixed_bank(**TABLE)
    mixed, _ = _run(bank, 3000, 256, _moving_by_entry(range(len(MIXED))))
    alone, _ = _run(_mixed_bank([MIXED[v] for v in rows], **TABLE), 3000, 256, _moving_by_entry(rows))
    assert np.count_nonzero(bank.fkey[:, int(bank.xi[0, K.XI_FFIX]):, 2]) > 0   # fresh fits were made
    assert np.array_equal(mixed[rows], alone)
    c = _moving_by_entry(range(len(MIXED)))(bank, 0, 3000)
    for v, voice in enumerate(_lone()):
        if voice.model == "rom":
            assert np.array_equal(voice.process(3000, c[v])[0], mixed[v])


def test_mixed_bank_reset_extend_begin_inactive_and_state():
    entries = [MIXED[0], MIXED[1]]
    bank = _mixed_bank(entries)
    lone = _lone(entries)
    c = bank.constant_controls(1000)
    out = bank.process(1000, c)
    for v in range(2):
        assert np.array_equal(out[v], lone[v].process(1000, c[v])[0])
    # extend by a rom and an exact voice: the existing states are kept bit for bit
    rows = bank.extend([MIXED[3][1], MIXED[2][1]], dt=[MIXED[3][2], MIXED[2][2]], model=["rom", "exact"],
                       harmonics=[0, None], max_delay=MAXD)
    assert list(rows) == [2, 3] and bank.models == ("exact", "rom", "rom", "exact")
    lone += [Voice("rom", MIXED[3][1], dt=MIXED[3][2], harmonics=0),
             Voice("exact", MIXED[2][1], dt=MIXED[2][2], max_delay=MAXD)]
    # reset the rom voice 1; voice 2 starts 100 samples into the block, voice 3 sits out
    bank.reset(1)
    lone[1] = Voice("rom", MIXED[1][1], dt=MIXED[1][2])
    c = bank.constant_controls(700)
    out = bank.process(700, c, active=np.array([True, True, True, False]),
                       begin=np.array([0, 0, 100, 0]))
    for v in range(2):
        assert np.array_equal(out[v], lone[v].process(700, c[v])[0])
    assert not out[2, :, :100].any() and not out[3].any()
    assert np.array_equal(out[2, :, 100:], lone[2].process(600, c[2, :, 100:].copy())[0])
    # get_state / set_state of a rom voice: the same block again gives the same output
    saved = bank.voices[1].get_state()
    first = bank.process(300, bank.constant_controls(300))[1].copy()
    bank.voices[1].set_state(saved)
    assert np.array_equal(bank.process(300, bank.constant_controls(300))[1], first)
    # a bank of rom voices only takes exact voices with any ring
    rb = _mixed_bank([MIXED[1]])
    assert rb.buf.shape[0] == 0
    rb.extend([PARAMS[0]], dt=[DTS[0]], max_delay=MAXD)
    c = rb.constant_controls(500)
    out = rb.process(500, c)
    for v, voice in enumerate(_lone([MIXED[1], MIXED[0]])):
        assert np.array_equal(out[v], voice.process(500, c[v])[0])


def test_a_failing_rom_voice_is_named_and_the_others_run_on():
    entries = MIXED[:4]
    bank = _mixed_bank(entries)
    lone = _lone(entries)
    c = bank.constant_controls(400)
    out = bank.process(400, c)
    for v in range(4):
        lone[v].process(400, c[v])
    # a non-finite control: refused before the block, no voice moves
    before = [v.get_state() for v in bank.voices]
    bad = bank.constant_controls(200)
    bad[3, K.C_V0, 50] = np.nan
    with pytest.raises(ParameterError, match=r"voice 3 \(rom\).*v0"):
        bank.process(200, bad)
    for v, st in zip(bank.voices, before):
        after = v.get_state()
        assert all(np.array_equal(st[k], after[k]) for k in st)
    # a non-finite state inside the kernel: the error names the voice after the block,
    # the other voices have run the whole block (equal to their lone voices)
    bank.rom_y[bank.row[1], 0] = np.nan
    c = bank.constant_controls(300)
    with pytest.raises(BowsynthError, match=r"voice 1 \(rom\).*non-finite.*mu=0\.2"):
        bank.process(300, c)
    assert bank.ne[1] == K.ERR_NONFINITE
    for v in (0, 2, 3):
        assert np.array_equal(bank.out[v], lone[v].process(300, c[v])[0]), v
    # reset, the failed voice starts again from rest; every voice equals its lone voice
    bank.reset(1)
    lone[1] = _lone(entries)[1]
    c = bank.constant_controls(300)
    out = bank.process(300, c)
    for v in range(4):
        assert np.array_equal(out[v], lone[v].process(300, c[v])[0]), v


def test_mixed_bank_arguments():
    with pytest.raises(ParameterError, match="model"):
        VoiceBank(PARAMS[:2], dt=DTS[:2], model=["exact", "modal"])
    with pytest.raises(ParameterError, match="entries"):
        VoiceBank(PARAMS[:2], dt=DTS[:2], model=["exact"])
    with pytest.raises(ParameterError, match="prefit_keys"):
        VoiceBank(PARAMS[:2], dt=DTS[:2], model="rom", prefit_keys=[None, [(0.01, 0.2, 0.01)]])
    with pytest.raises(ParameterError, match="harmonics"):
        VoiceBank(PARAMS[:1], dt=DTS[:1], model="rom", harmonics=-1)
