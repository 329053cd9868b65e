"""The command line: exit status 0 / 2 (one-line message on stderr) / 130."""
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf

from bowsynth.cli import main

ROOT = Path(__file__).resolve().parent.parent


def run(argv, capsys):
    rc = main(argv)
    out, err = capsys.readouterr()
    return rc, out, err


def test_presets_listing(capsys):
    rc, out, err = run(["presets"], capsys)
    assert rc == 0 and err == ""
    from bowsynth.presets import preset_names
    for n in preset_names():
        assert any(line.startswith(n + " ") for line in out.splitlines()), n
    assert "[paper]" in out and "[instrument]" in out and "f0=220.00 Hz" in out
    rc, out, _ = run(["presets", "cello_a"], capsys)
    assert rc == 0 and "c = " in out and "v0/mu" in out


def test_commands_without_the_engine_do_not_load_numba():
    """The parser of every command and `bowsynth presets` start without numba (issue 10:
    `presets` took 0.62 s, half of it numba, because the MIDI command's module imported the
    engine for its instrument tables)."""
    code = ("import sys; from bowsynth.cli import build_parser, main; build_parser(); "
            "rc = main(['presets']); print(rc, 'numba' in sys.modules)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert r.stdout.split("\n")[-2] == "0 False", r.stdout


def test_render_writes_wav_and_sidecar(tmp_path, capsys):
    out = tmp_path / "note.wav"
    rc, so, err = run(["render", "--preset", "violin_a", "--duration", "0.4", "--fs", "44100",
                       "--out", str(out), "--subtype", "PCM_16", "--normalize", "-6",
                       "--v0", "0:0, 0.05:0.2", "--vibrato-rate", "5", "--vibrato-depth", "10"], capsys)
    assert rc == 0, err
    assert err == "" and so.startswith(f"wrote {out}")
    info = sf.info(str(out))
    assert (info.samplerate, info.frames, info.subtype) == (44100, 17640, "PCM_16")
    meta = json.loads((tmp_path / "note.wav.json").read_text())
    assert meta["dither"] == "TPDF +-1 LSB" and meta["normalize_dbfs"] == -6.0
    assert meta["controls"]["vibrato_depth"] == 10.0 and meta["command"].startswith("bowsynth")
    # no overwrite without -f; with it, fine
    rc, _, err = run(["render", "--duration", "0.2", "--out", str(out)], capsys)
    assert rc == 2 and "exists" in err and err.count("\n") == 1
    rc, _, err = run(["render", "--duration", "0.2", "--out", str(out), "--force", "-q"], capsys)
    assert rc == 0 and sf.info(str(out)).frames == 9600


def test_exact_plays_a_dimensionless_kirchhoff_carrier_preset(tmp_path, capsys):
    out = tmp_path / "g.wav"
    rc, so, err = run(["render", "--preset", "paper_gamma10_vw", "--model", "exact",
                       "--duration", "0.5", "--out", str(out), "-q"], capsys)
    assert rc == 0, err
    meta = json.loads((tmp_path / "g.wav.json").read_text())
    assert meta["model"] == "exact" and meta["params_dimensionless"]["Gamma"] == 10.0
    y, _ = sf.read(str(out))
    assert np.std(y[len(y) // 2:]) > 0.05          # a sounding note, normalised to -1 dBFS


def test_default_output_name(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    rc, _, err = run(["render", "--duration", "0.2", "-q", "--gain", "0", "--subtype", "FLOAT"], capsys)
    assert rc == 0, err
    assert sorted(os.listdir(tmp_path)) == ["default.wav", "default.wav.json"]


def test_control_file(tmp_path, capsys):
    c = tmp_path / "gesture.toml"
    c.write_text('duration = 0.5\n[controls]\nv0 = "0:0, 0.1:0.15, 0.3:-0.15"\nforce = 1.0\n')
    out = tmp_path / "g.wav"
    rc, _, err = run(["render", "--controls", str(c), "--out", str(out), "-q"], capsys)
    assert rc == 0, err
    assert sf.info(str(out)).frames == 24000


@pytest.mark.parametrize("argv, words", [
    (["render", "--preset", "nosuch"], ["preset 'nosuch' not found"]),
    (["render", "--v0", "0:0, 1"], ["v0", "cannot read"]),
    (["render", "--bow-force", "-2"], ["force", "valid range"]),
    (["render", "--position", "1.5"], ["position", "valid range"]),
    (["render", "--fs", "1000"], ["fs = 1000"]),
    (["render", "--duration", "-1"], ["duration"]),
    (["render", "--normalize", "-3", "--gain", "0"], ["not allowed with"]),
    (["render", "--normalize", "3"], ["normalize"]),
    (["render", "--oversample", "0"], ["oversample"]),
    (["render", "--preset", "violin_e", "--position", "0.02", "--oversample", "2"], ["too small"]),
    (["render", "--subtype", "PCM_8"], ["invalid choice"]),
    (["render", "--model", "modal"], ["invalid choice"]),
    (["render", "--controls", "/nonexistent/c.toml"], ["cannot read control file"]),
    (["render", "--out", "x.mp3"], [".wav"]),
    (["render", "--out", "/nonexistent/dir/x.wav"], ["does not exist"]),
    (["render", "--frobnicate"], ["unrecognized"]),
    (["presets", "nosuch"], ["not found"]),
    ([], ["required"]),
])
def test_bad_input_exit_2_one_line(argv, words, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    rc, out, err = run(argv, capsys)
    assert rc == 2
    assert err.count("\n") == 1 and err.startswith("bowsynth"), err
    for w in words:
        assert w in err, (w, err)
    assert not list(tmp_path.glob("*.wav"))


def test_bad_preset_file(tmp_path, capsys):
    p = tmp_path / "mine.toml"
    p.write_text((ROOT / "presets" / "cello_a.toml").read_text().replace("Q = 100.0", "Q = -5"))
    rc, _, err = run(["render", "--preset", str(p), "--out", str(tmp_path / "m.wav")], capsys)
    assert rc == 2 and str(p) in err and "string.Q" in err and "(0.5, 1e+06]" in err
    assert err.count("\n") == 1


def test_keyboard_interrupt_exit_130_leaves_no_file(tmp_path, capsys, monkeypatch):
    import bowsynth.audio as audio

    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(audio, "render_full", interrupted)
    out = tmp_path / "i.wav"
    rc, _, err = run(["render", "--out", str(out)], capsys)
    assert rc == 130 and "interrupted" in err
    assert list(tmp_path.iterdir()) == []


def test_real_process_exit_status(tmp_path):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(Path(__import__("bowsynth").__file__).parent.parent),
                                                       os.environ.get("PYTHONPATH", "")]))
    r = subprocess.run([sys.executable, "-m", "bowsynth.cli", "render", "--preset", "nosuch"],
                       capture_output=True, text=True, cwd=tmp_path, env=env, timeout=120)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and r.stdout == ""
    r = subprocess.run([sys.executable, "-m", "bowsynth.cli", "render", "--help"],
                       capture_output=True, text=True, cwd=tmp_path, env=env, timeout=120)
    assert r.returncode == 0 and "--bow-force" in r.stdout and "--force" in r.stdout


class _Stream:
    def __init__(self, tty):
        self.tty, self.text = tty, ""

    def isatty(self):
        return self.tty

    def write(self, s):
        self.text += s

    def flush(self):
        pass


def test_progress_bar_only_on_a_terminal_and_only_for_long_renders(monkeypatch):
    from bowsynth import cli
    clock = iter([0.0, 0.1, 0.2, 0.3])                  # a fast render: never shown
    monkeypatch.setattr(cli.time, "perf_counter", lambda: next(clock))
    s = _Stream(True)
    bar = cli._Progress(s)
    for f in (0.3, 0.6, 1.0):
        bar(f)
    bar.done()
    assert s.text == ""
    clock = iter([0.0, 1.0, 2.0, 3.0])                  # 1 s for 10 %: ~10 s in all
    monkeypatch.setattr(cli.time, "perf_counter", lambda: next(clock))
    s = _Stream(True)
    bar = cli._Progress(s)
    bar(0.1)
    bar(0.2)
    bar.done()
    assert "10.0%" in s.text and "20.0%" in s.text and s.text.endswith("\r")
    s = _Stream(False)                                   # not a terminal: silent
    clock = iter([0.0, 1.0, 2.0])
    bar = cli._Progress(s)
    bar(0.1)
    bar.done()
    assert s.text == ""


def test_warmup_compiles_every_kernel_family(capsys):
    from bowsynth.cli import main
    assert main(["warmup"]) == 0
    err = capsys.readouterr().err
    assert "kernels compiled and cached" in err and "reference solvers" in err
