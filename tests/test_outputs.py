"""Output files: streamed renders, blockwise quantisation, the WAV + sidecar (+ report)
set written together, signals, stale temporary files (issue 12, items 4 and 5)."""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf

from bowsynth.audio import render_full
from bowsynth.cli import main
from bowsynth.errors import OutputFileError
from bowsynth.wavio import Quantizer, Spool, atomic_outputs, quantize, remove_stale_parts, write_wav

PKG_PARENT = str(Path(__file__).resolve().parents[1])


@pytest.mark.parametrize("subtype", ["PCM_16", "PCM_24", "FLOAT"])
@pytest.mark.parametrize("channels", [1, 2])
def test_blockwise_quantisation_equals_the_whole(subtype, channels):
    rng = np.random.default_rng(3)
    x = 1.2 * rng.standard_normal((5000, channels)) / 3
    if channels == 1:
        x = x[:, 0]
    whole, clipped = quantize(x, subtype, seed=11)
    q = Quantizer(subtype, seed=11, total=x.size)
    parts = np.concatenate([q.block(x[a:a + 777]) for a in range(0, len(x), 777)])
    counted = q.over if subtype == "FLOAT" else q.clipped
    assert np.array_equal(whole, parts) and counted == clipped and clipped > 0


def test_spooled_render_writes_the_same_wav_as_the_array(tmp_path):
    kw = dict(preset="violin_a", duration=0.5, controls={"vibrato_depth": 15.0})
    mem = render_full(**kw)
    write_wav(tmp_path / "mem.wav", mem.samples, mem.fs, subtype="PCM_16", seed=5, info={})
    with Spool(tmp_path / "disk.wav") as sp:
        r = render_full(**kw, spool=sp)
        assert r.samples is None and sp.frames == mem.samples.size
        assert r.info["gain_db"] == mem.info["gain_db"] and r.info["peak_dbfs"] == mem.info["peak_dbfs"]
        write_wav(tmp_path / "disk.wav", sp, r.fs, subtype="PCM_16", seed=5, info={})
        spool_file = sp.path
    assert not spool_file.exists()
    a, _ = sf.read(tmp_path / "mem.wav", dtype="int16")
    b, _ = sf.read(tmp_path / "disk.wav", dtype="int16")
    assert np.array_equal(a, b)


def test_cli_render_streams_and_matches_the_api(tmp_path):
    out = tmp_path / "n.wav"
    assert main(["render", "--preset", "default", "--duration", "0.4", "--out", str(out), "-q"]) == 0
    api = render_full("default", 0.4)
    x, fs = sf.read(out, dtype="int32")
    y = np.rint(np.clip(api.samples, -1, 1) * 8388607.0).astype(np.int32) << 8
    assert np.array_equal(x, y)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["n.wav", "n.wav.json"]


def test_the_set_appears_together_or_not_at_all(tmp_path):
    a, b = tmp_path / "a.wav", tmp_path / "a.wav.json"

    def ok(tmp):
        Path(tmp).write_text("x")

    def boom(tmp):
        Path(tmp).write_text("half")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        atomic_outputs([a, b], [ok, boom], overwrite=False)
    assert list(tmp_path.iterdir()) == []
    # a target that appeared meanwhile is not replaced without overwrite, and no half set stays
    b.write_text("someone else's")
    with pytest.raises(OutputFileError, match="appeared"):
        atomic_outputs([a, b], [ok, ok], overwrite=False)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.wav.json"]
    assert b.read_text() == "someone else's"
    atomic_outputs([a, b], [ok, ok], overwrite=True)
    assert a.read_text() == b.read_text() == "x"


def test_stale_parts_of_dead_writers_are_removed(tmp_path):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    target = tmp_path / "s.wav"
    stale = [tmp_path / f".s.wav.{dead.pid}.0a1b2c3d.part", tmp_path / f".s.wav.json.{dead.pid}.ffffffff.part"]
    live = tmp_path / f".s.wav.{os.getppid()}.00000000.part"          # a running process's
    other = tmp_path / f".t.wav.{dead.pid}.00000000.part"             # another target's
    for p in stale + [live, other]:
        p.write_bytes(b"x")
    assert remove_stale_parts(target) == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([live.name, other.name])


def _env():
    return dict(os.environ, PYTHONPATH=os.pathsep.join([PKG_PARENT, os.environ.get("PYTHONPATH", "")]))


@pytest.mark.parametrize("sig,code", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_a_signal_during_the_render_leaves_nothing(tmp_path, sig, code):
    # the child gets SIGINT's default disposition, as from a shell: a test run started in the
    # background (SIGINT ignored, which children inherit) would otherwise send it in vain
    p = subprocess.Popen([sys.executable, "-m", "bowsynth.cli", "render", "--duration", "60",
                          "--out", str(tmp_path / "long.wav")], cwd=tmp_path, env=_env(),
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.time() + 120
    while time.time() < deadline and not any(tmp_path.iterdir()):   # the spool exists: rendering
        time.sleep(0.05)
    time.sleep(0.3)
    p.send_signal(sig)
    _, err = p.communicate(timeout=120)
    assert p.returncode == code, err
    assert err.strip().splitlines()[-1] in ("bowsynth: terminated", "bowsynth: interrupted")
    assert list(tmp_path.iterdir()) == []
