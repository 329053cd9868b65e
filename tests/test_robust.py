"""Bad input, faults and long runs (issue 12): every case the issue lists gives a
BowsynthError with a bounded one-line message (exit 2 on the command line), is
refused before any work, or plays; nothing hangs or crashes."""
import json
import math
import os
import shutil
import signal
import stat
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf

import bowsynth
from bowsynth import _kernels as K
from bowsynth.cli import main
from bowsynth.controls import load_control_file
from bowsynth.engine import Voice, simulate
from bowsynth.errors import (BowsynthError, InputFileError, InstabilityError, OutputFileError,
                             ParameterError)
from bowsynth.presets import load_preset
from bowsynth.validate import MAX_NUMBER_CHARS, QUOTE_CHARS, number, parse_number, quote

ROOT = Path(__file__).resolve().parent.parent
PKG_PARENT = str(Path(bowsynth.__file__).resolve().parent.parent)
P = {"mu": 0.8, "v0": 0.1, "xi": 0.2, "beta": 0.01}
HYP = dict(P, friction={"law": "hyperbolic", "ratio": 0.5, "vc": 0.05})
GOOD_PRESET = (ROOT / "presets" / "cello_a.toml").read_text()


def run(argv, capsys):
    rc = main(argv)
    out, err = capsys.readouterr()
    return rc, out, err


def one_line(err):
    return err.count("\n") == 1 and err.startswith("bowsynth") and len(err) < 700


# ---------------------------------------------------------------------------
# the validators
# ---------------------------------------------------------------------------
def test_numbers_cannot_overflow_and_messages_stay_short():
    for bad in (10 ** 400, -10 ** 400, float("nan"), float("inf"), True, "1", None, [1.0]):
        with pytest.raises(ParameterError) as e:
            number(bad, "x", 0.0, 1.0)
        assert len(str(e.value)) < 200
    assert number(10 ** 3, "x", 0, 10 ** 4) == 1000.0
    assert number(np.float32(0.5), "x", 0, 1) == 0.5
    with pytest.raises(ParameterError, match="too long"):
        parse_number("1" * 5001, "pitch")
    with pytest.raises(ParameterError, match="not finite"):
        parse_number("1e400", "pitch")
    assert parse_number("-1.5e-3", "v") == -1.5e-3
    assert len(quote("x" * 10 ** 6)) < QUOTE_CHARS + 40
    assert MAX_NUMBER_CHARS < 400


# ---------------------------------------------------------------------------
# presets and control files
# ---------------------------------------------------------------------------
def _preset_error(tmp_path, data: bytes):
    p = tmp_path / "bad.toml"
    p.write_bytes(data)
    with pytest.raises(InputFileError) as e:
        load_preset(str(p))
    msg = str(e.value)
    assert str(p) in msg and "\n" not in msg and len(msg) < 600, msg
    return msg


def test_preset_encodings_big_numbers_and_nesting(tmp_path):
    assert "not UTF-8" in _preset_error(tmp_path, GOOD_PRESET.encode("utf-16"))
    flipped = bytearray(GOOD_PRESET.encode())
    flipped[10] ^= 0x80
    assert "not UTF-8" in _preset_error(tmp_path, bytes(flipped))
    huge = GOOD_PRESET.replace("tension_N = 160.0", "tension_N = 1" + "0" * 400)
    assert "tension_N" in _preset_error(tmp_path, huge.encode())
    longer = GOOD_PRESET.replace("tension_N = 160.0", "tension_N = 1" + "0" * 5000)
    assert "not valid TOML" in _preset_error(tmp_path, longer.encode())
    deep = GOOD_PRESET.replace("Q = 100.0", "Q = " + "[" * 5000 + "]" * 5000)
    assert "nested too deeply" in _preset_error(tmp_path, deep.encode())
    big = GOOD_PRESET + "# " + "x" * (2 << 20) + "\n"
    assert "larger than" in _preset_error(tmp_path, big.encode())
    long_text = GOOD_PRESET.replace('description = "', 'description = "' + "d" * 5000)
    assert "at most 200" in _preset_error(tmp_path, long_text.encode())


def test_control_files_limited_decoded_and_checked(tmp_path):
    t0 = time.perf_counter()
    with pytest.raises(InputFileError, match="larger than"):
        load_control_file("/dev/zero")
    assert time.perf_counter() - t0 < 5.0
    with pytest.raises(InputFileError, match="cannot read"):
        load_control_file(tmp_path)                      # a folder
    with pytest.raises(InputFileError, match="embedded null byte"):
        load_control_file("a\0b.toml")
    with pytest.raises(ParameterError, match="must be a path"):
        load_control_file(123)
    cases = {
        "a.json": (b'{"controls": {"v0": ' + b"[" * 100000 + b"]" * 100000 + b"}}", "nested too deeply"),
        "b.toml": ("[controls]\npitch = " + "1" * 401 + "\n", "pitch"),
        "c.toml": ("[controls]\npitch = " + "1" * 5001 + "\n", "not valid TOML"),
        "d.toml": ('[controls]\npitch = "0:' + "1" * 401 + '"\n', "too long for a number"),
        "e.json": ('{"controls": {"v0": 1e400}}', "v0"),
        "f.json": ('{"controls": {"v0": NaN}}', "v0"),
        "g.toml": ("\ufeffduration = 1".encode("utf-16"), "not UTF-8"),
        "h.toml": ("duration = " + "9" * 400 + "\n", "duration"),
        "i.toml": ('[controls]\n"' + "k" * 10000 + '" = 1\n', "unknown control"),
    }
    for name, (text, words) in cases.items():
        p = tmp_path / name
        p.write_bytes(text if isinstance(text, bytes) else text.encode())
        with pytest.raises(InputFileError) as e:
            load_control_file(p)
        msg = str(e.value)
        assert words in msg and str(p) in msg and len(msg) < 600, (name, msg)


# ---------------------------------------------------------------------------
# the engine API
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("call, words", [
    (lambda: simulate("exact", HYP, 1.0, dt=0.01, controls={"vc": 0.0}), "vc"),
    (lambda: simulate("exact", HYP, 1.0, dt=0.01, controls={"vc": -1.0}), "vc"),
    (lambda: simulate("exact", HYP, 1.0, dt=0.01, controls={"ratio": 5.0}), "ratio"),
    (lambda: simulate("rom", HYP, 1.0, dt=0.01, controls={"ratio": -1.0}), "ratio"),
    (lambda: simulate("exact", HYP, 1.0, dt=0.01, controls={"v0": lambda t: np.zeros((2, 3))}), "shape"),
    (lambda: simulate("exact", HYP, 1.0, dt=0.01, controls={"v0": lambda t: 1 / 0}), "function failed"),
    (lambda: simulate("exact", HYP, 1.0, dt=0.01, controls={"dt": 0.0}), "dt"),
    (lambda: simulate("exact", dict(P, mu=10 ** 400), 1.0, dt=0.01), "mu"),
    (lambda: simulate("exact", P, 1e-5, dt=0.01), "half a step"),
    (lambda: simulate("exact", P, 10 ** 400, dt=0.01), "duration"),
    (lambda: simulate("exact", P, 1e12, dt=0.01), "at most"),
    (lambda: Voice("exact", P, dt=0.01, max_delay=float("nan")), "max_delay"),
    (lambda: Voice("exact", P, dt=0.01, max_delay=1e12), "max_delay"),
    (lambda: Voice("exact", P, dt=2e-7), "delay lines"),
    (lambda: Voice("exact", P, dt=0.01).process(-1), "n (samples)"),
    (lambda: Voice("exact", P, dt=0.01).process(2.5), "n (samples)"),
    (lambda: Voice("exact", P, dt=0.01).set_state({"foo": 1}), "unknown state key"),
    (lambda: Voice("rom", P, dt=0.01).set_state({"y": np.zeros(5)}), "shape"),
    (lambda: Voice("rom", P, dt=0.01).set_state({"y": ["a", "b", "c"]}), "must be numbers"),
    (lambda: Voice("exact", HYP, dt=0.01).process(10, np.zeros((K.N_CTRL, 10))), "control"),
    (lambda: Voice("rom", HYP, dt=0.01).process(10, np.zeros((K.N_CTRL, 10))), "control"),
    (lambda: Voice("rom", P, dt=0.01, substeps=10 ** 400), "substeps"),
    (lambda: Voice("exact", P, dt="0.01"), "dt"),
])
def test_api_errors_are_parameter_errors(call, words):
    with pytest.raises(ParameterError) as e:
        call()
    assert words in str(e.value) and len(str(e.value)) < 500, str(e.value)


def test_control_bounds_are_numpys_and_find_every_nan():
    """_kernels.control_bounds (four interleaved chains): the rows' min and max of
    ctrl[:, i0:n] as numpy computes them, NaN for a row holding a NaN wherever it stands
    (every position modulo the four chains, and the tail)."""
    rng = np.random.default_rng(5)
    ctrl = rng.normal(size=(K.N_CTRL, 23))
    lo = np.empty(K.N_CTRL)
    hi = np.empty(K.N_CTRL)
    for i0, n in ((0, 23), (3, 23), (5, 6), (2, 21), (7, 7)):
        K.control_bounds(ctrl, i0, n, lo, hi)
        if n > i0:
            assert np.array_equal(lo, ctrl[:, i0:n].min(axis=1))
            assert np.array_equal(hi, ctrl[:, i0:n].max(axis=1))
        else:
            assert np.all(lo == math.inf) and np.all(hi == -math.inf)
    for pos in range(2, 23):
        c = ctrl.copy()
        c[pos % K.N_CTRL, pos] = math.nan
        K.control_bounds(c, 2, 23, lo, hi)
        bad = np.isnan(c[:, 2:]).any(axis=1)
        assert np.array_equal(np.isnan(lo), bad) and np.array_equal(np.isnan(hi), bad)
        assert np.array_equal(lo[~bad], c[~bad, 2:].min(axis=1))


def test_control_dt_below_the_construction_step():
    # a Voice refuses a step its delay lines cannot hold ...
    v = Voice("exact", HYP, dt=0.01)
    c = v.constant_controls(64)
    c[K.C_DT] = 0.005
    with pytest.raises(ParameterError, match="max_delay >= 40"):
        v.process(64, c)
    # ... simulate sizes them for the smallest step: the same as a native run
    ctl = simulate("exact", HYP, 6.0, dt=0.01, controls={"dt": np.full(600, 0.005)})
    nat = simulate("exact", HYP, 3.0, dt=0.005)
    assert ctl.t.size == 600 and np.array_equal(ctl.signals["bridge_force"], nat.signals["bridge_force"])
    # a step between: fine with the lines sized for the smallest
    v2 = Voice("exact", HYP, dt=0.01, max_delay=401)
    c2 = v2.constant_controls(64)
    c2[K.C_DT] = 0.005
    out, _ = v2.process(64, c2)
    assert np.all(np.isfinite(out))


@pytest.mark.parametrize("beta", [1e-308, 1e-250, 1e-200, 1e-100, 1e-20])
def test_tiny_beta_plays_like_the_limit(beta):
    """Loss kernels narrower than A_TINY samples are the identity: beta -> 0+ (with the
    piecewise-parabolic cells of beta > 0) is approached continuously, no ZeroDivisionError.
    (dt = 0.0093: delays off the sample grid, so no jump sits exactly on a sample.)"""
    ref = simulate("exact", dict(P, beta=1e-13), 8.0, dt=0.0093).signals["bridge_force"]
    x = simulate("exact", dict(P, beta=beta), 8.0, dt=0.0093).signals["bridge_force"]
    assert np.all(np.isfinite(x))
    assert np.max(np.abs(x - ref)) < 1e-10 * np.max(np.abs(ref))


def test_the_effective_hang_is_bounded():
    t0 = time.perf_counter()
    with pytest.raises(InstabilityError, match="refitting the loss filters"):
        simulate("exact", {"mu": 0.8, "v0": 0.1, "xi": 0.2, "beta": 0.999, "Gamma": 1e4,
                           "friction": "coulomb"}, 4.0, dt=1e-4)
    assert time.perf_counter() - t0 < 60.0


def test_failure_codes_are_named_and_distinct():
    codes = [K.ERR_SHORT_DELAY, K.ERR_EVENTS, K.ERR_NONFINITE, K.ERR_TENSION, K.ERR_WORK,
             K.ERR_SUBSTEP, K.ERR_KNOTS, K.ERR_FOLD]
    assert len(set(codes)) == len(codes) and all(c < 0 for c in codes)
    v = Voice("rom", P, dt=0.01)
    for code in codes:                       # every code has its own message
        with pytest.raises(BowsynthError) as e:
            v._raise(code, v.constant_controls(1))
        assert "v0=0.1" in str(e.value)


GRID = [  # (model, beta, xi, mu, Gamma, dt, law) spanning the ranges
    ("exact", 1e-300, 0.2, 1.0, 0.0, 0.05, 0), ("rom", 1e-300, 0.5, 1e-6, 1.0, 0.05, 1),
    ("exact", 0.999, 0.2, 10.0, 1e4, 0.05, 0), ("rom", 0.999, 0.5, 10.0, 1e4, 0.5, 0),
    ("exact", 0.3, 1e-4, 1.0, 0.0, 0.05, 1), ("rom", 0.3, 1e-4, 1.0, 0.0, 0.05, 2),
    ("exact", 0.01, 0.9999, 1.0, 1.0, 0.01, 2), ("rom", 0.01, 0.9999, 100.0, 1.0, 0.01, 1),
    ("exact", 0.01, 0.2, 1e-6, 0.0, 1e-5, 1), ("rom", 0.01, 0.2, 1e-6, 0.0, 1e-5, 1),
    ("exact", 0.9, 0.5, 0.01, 1e4, 0.5, 1), ("rom", 0.9, 0.2, 0.01, 1e4, 1e-3, 2),
    ("exact", 1e-20, 0.5, 10.0, 1.0, 1e-3, 2), ("rom", 1e-20, 0.01, 10.0, 1e4, 0.5, 0),
    ("exact", 0.0, 0.01, 1.0, 1e4, 1e-3, 0), ("rom", 0.0, 0.9, 1.0, 0.0, 1e-3, 1),
]
LAWS = ["coulomb", {"law": "hyperbolic", "ratio": 0.5, "vc": 0.05},
        {"law": "exponential", "ratio": 0.2, "vc": 1e-3}]


@pytest.mark.parametrize("model, beta, xi, mu, Gamma, dt, law", GRID)
def test_extreme_parameters_play_or_fail_cleanly(model, beta, xi, mu, Gamma, dt, law):
    p = dict(mu=mu, v0=0.1, xi=xi, beta=beta, Gamma=Gamma, friction=LAWS[law])
    t0 = time.perf_counter()
    try:
        r = simulate(model, p, 100 * dt, dt=dt)
    except BowsynthError as e:
        assert len(str(e)) < 700
    else:
        assert all(np.all(np.isfinite(v)) for v in r.signals.values())
    assert time.perf_counter() - t0 < 30.0


# ---------------------------------------------------------------------------
# the command line
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("argv, words", [
    (["render", "--duration", "1e-5"], ["half a sample"]),
    (["render", "--duration", "inf"], ["duration"]),
    (["render", "--seed", "-1", "--subtype", "PCM_16"], ["--seed"]),
    (["render", "--seed", "-1", "--subtype", "PCM_24"], ["--seed"]),
    (["render", "--seed", "9" * 30], ["--seed"]),
    (["render", "--fs", "1" * 5000], ["invalid int"]),
    (["render", "--gain", "nan"], ["gain"]),
    (["render", "--highpass", "1e400"], ["highpass"]),
    (["render", "--highpass", "1e-308"], ["at least 0.1 Hz"]),
    (["render", "--controls", "/dev/zero"], ["larger than"]),
    (["render", "--pitch", "0:" + "1" * 5001], ["too long"]),
    (["render", "--preset", "x" * 5000], ["preset"]),
    (["render", "--preset", "a\0b"], ["preset"]),
    (["render", "--out", "/proc/x.wav"], ["cannot create a file"]),
    (["render", "--out", "n" * 251 + ".wav"], ["longer than the folder allows"]),
    (["render", "--out", "a\0.wav"], ["without NUL"]),
    (["render", "--out", "d" * 300 + "/x.wav"], ["too long"]),
    (["bench", "--seconds", "inf"], ["--seconds"]),
    (["bench", "--seconds", "1e-9"], ["--seconds"]),
    (["bench", "--repeats", "0"], ["--repeats"]),
])
def test_bad_input_is_one_line_exit_2_before_any_work(argv, words, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    t0 = time.perf_counter()
    rc, out, err = run(argv, capsys)
    assert rc == 2 and one_line(err), err
    for w in words:
        assert w in err, (w, err)
    assert time.perf_counter() - t0 < 10.0          # refused before the render
    assert not list(tmp_path.iterdir())


def test_output_paths_checked_up_front(tmp_path, capsys):
    link = tmp_path / "dangling.wav"
    link.symlink_to(tmp_path / "nowhere" / "x.wav")
    rc, _, err = run(["render", "--out", str(link)], capsys)
    assert rc == 2 and "dangling symlink" in err and one_line(err)
    assert link.is_symlink()
    (tmp_path / "side.wav.json").mkdir()
    rc, _, err = run(["render", "--out", str(tmp_path / "side.wav"), "-f"], capsys)
    assert rc == 2 and "is a folder" in err
    (tmp_path / "dir.wav").mkdir()
    rc, _, err = run(["render", "--out", str(tmp_path / "dir.wav"), "-f"], capsys)
    assert rc == 2 and "is a folder" in err
    # the longest legal name: the temporary name is no longer than it
    name = "n" * 246 + ".wav"                          # + ".json" = 255 bytes
    rc, _, err = run(["render", "--duration", "0.01", "--out", str(tmp_path / name), "-q"], capsys)
    assert rc == 0, err
    assert sf.info(str(tmp_path / name)).frames == 480 and (tmp_path / (name + ".json")).is_file()
    with pytest.raises(OutputFileError):
        bowsynth.render(duration=0.01, out=str(tmp_path / name))       # exists now
    with pytest.raises(ParameterError, match="seed"):
        bowsynth.render(duration=0.01, out=str(tmp_path / "s.wav"), seed=-3)


def test_warnings_for_a_huge_gain_and_an_all_zero_output(tmp_path, capsys):
    rc, _, err = run(["render", "--v0", "1e-308", "--duration", "0.02", "-q",
                      "--out", str(tmp_path / "quiet.wav")], capsys)
    assert rc == 0 and "bowsynth: warning: normalising to -1 dBFS takes a gain of +6" in err
    assert err.count("\n") == 1
    p = tmp_path / "tiny.toml"
    p.write_text((ROOT / "presets" / "paper_gamma10.toml").read_text()
                 .replace("xi = 0.7071067811865476", "xi = 5e-324").replace("Gamma = 10.0", "Gamma = 0.0"))
    rc, _, err = run(["render", "--preset", str(p), "--duration", "0.02", "-q",
                      "--out", str(tmp_path / "zero.wav")], capsys)
    assert rc == 0 and "bowsynth: warning: the output is all zero" in err
    assert np.all(sf.read(str(tmp_path / "zero.wav"))[0] == 0.0)


def test_debug_traceback_and_internal_errors(capsys, monkeypatch, tmp_path):
    rc, _, err = run(["render", "--duration", "1e-5", "--debug"], capsys)
    assert rc == 2 and "Traceback" in err and err.strip().endswith("half a sample at 48000 Hz")
    import bowsynth.audio as audio

    def broken(*a, **k):
        raise RuntimeError("a bug\nover two lines")

    monkeypatch.setattr(audio, "render_full", broken)
    rc, _, err = run(["render", "--out", str(tmp_path / "b.wav")], capsys)
    assert rc == 1 and one_line(err) and "internal error: RuntimeError: a bug over two lines" in err
    assert "--debug" in err
    rc, _, err = run(["render", "--out", str(tmp_path / "b.wav"), "--debug"], capsys)
    assert rc == 1 and "Traceback" in err


def _env(**extra):
    return dict(os.environ, PYTHONPATH=os.pathsep.join([PKG_PARENT, os.environ.get("PYTHONPATH", "")]),
                **extra)


def _wait_for_mapping(p, marker, timeout=120.0):
    """Block until the child process `p` has the shared object `marker` mapped (that is, it
    is inside that library's import) or has exited; True if the marker was seen."""
    t_end = time.monotonic() + timeout
    while p.poll() is None and time.monotonic() < t_end:
        try:
            with open(f"/proc/{p.pid}/maps") as f:
                if marker in f.read():
                    return True
        except OSError:
            return False
        time.sleep(0.001)
    return False


@pytest.mark.skipif(not os.path.exists("/proc/self/maps"), reason="needs /proc/PID/maps")
def test_ctrl_c_during_start_up_is_one_line_130(tmp_path):
    """SIGINT while the engine's modules are being imported (numpy, numba and llvmlite, the
    kernels' cache): one line, status 130 (or the death by SIGINT that Python chooses when
    an import machinery callback swallowed the KeyboardInterrupt: also 130 in a shell).

    The signal is sent at start-up phases seen in the child's memory map, not after fixed
    delays: a delay lands before the interpreter has installed its own handler on a loaded
    machine (a death by SIGINT before any of bowsynth runs, which no program can report)."""
    phases = [("numpy", 0.0), ("llvmlite", 0.0), ("llvmlite", 0.5), ("llvmlite", 1.5)]
    seen = 0
    for k, (marker, after) in enumerate(phases):
        p = subprocess.Popen([sys.executable, "-m", "bowsynth.cli", "render", "--duration", "30",
                              "--out", str(tmp_path / f"i{k}.wav")], cwd=tmp_path, env=_env(),
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                             preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
        reached = _wait_for_mapping(p, marker)
        time.sleep(after)
        p.send_signal(signal.SIGINT)
        _, err = p.communicate(timeout=120)
        assert reached, (marker, p.returncode, err)
        assert p.returncode in (0, 130, -signal.SIGINT), (marker, after, p.returncode, err)
        outputs = sorted(f.name for f in tmp_path.iterdir())
        if outputs == [f"i{k}.wav", f"i{k}.wav.json"]:  # finished before the signal, or the
            assert err == ""                            # signal came as the interpreter exited
            for f in tmp_path.iterdir():
                f.unlink()
            continue
        seen += 1
        assert p.returncode != 0, (marker, after, err)
        assert err == "bowsynth: interrupted\n", (marker, after, err)
        assert not list(tmp_path.iterdir())
    assert seen


def test_bench_short_and_invalid_runs():
    r = subprocess.run([sys.executable, "-m", "bowsynth.cli", "bench", "--seconds", "0.001",
                        "--repeats", "1", "--json"], capture_output=True, text=True, env=_env(),
                       timeout=600)
    assert r.returncode == 0, r.stderr
    res = json.loads(r.stdout)
    assert res["baseline_stk_like_waveguide"]["ns_per_sample"] > 0 and math.isfinite(res["rom"]["ns_per_sample"])


# ---------------------------------------------------------------------------
# numba's cache in a read-only environment
# ---------------------------------------------------------------------------
def _readonly_copy(base: Path) -> Path:
    """The package in a folder nobody can cache in: read-only, and a regular file where
    numba's in-tree cache folder would go (which stops root too)."""
    dst = base / "site"
    pkg = dst / "bowsynth"
    shutil.copytree(Path(bowsynth.__file__).parent, pkg,
                    ignore=shutil.ignore_patterns("__pycache__", "*.nbi", "*.nbc"))
    (pkg / "__pycache__").write_text("not a folder")
    for d, dirs, files in os.walk(dst):
        for f in files:
            os.chmod(os.path.join(d, f), 0o444)
        os.chmod(d, 0o555)
    return dst


def _import(site: Path, env: dict, no_tmp: bool = False):
    code = ("import warnings; warnings.simplefilter('always');"
            + ("import tempfile; tempfile.tempdir = '/dev/null/tmp';" if no_tmp else "")
            + "import bowsynth._kernels as K, bowsynth._jit as J, numba;"
            "print(J.CACHE, numba.config.CACHE_DIR)")
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=dict(env, PYTHONPATH=str(site)), timeout=300, cwd=str(site))


@pytest.mark.skipif(not hasattr(os, "geteuid"), reason="POSIX permissions")
def test_unwritable_cache_falls_back_to_a_private_temporary_folder():
    base = Path(tempfile.mkdtemp(prefix="bowsynth-ro-"))
    try:
        site = _readonly_copy(base)
        tmp = base / "tmp"
        tmp.mkdir()
        env = dict(os.environ, HOME="/dev/null/home", XDG_CACHE_HOME="/dev/null/cache",
                   NUMBA_CACHE_DIR="/dev/null/numba", TMPDIR=str(tmp))
        r = _import(site, env)
        assert r.returncode == 0, r.stderr
        flag, where = r.stdout.split()
        assert flag == "True" and where == str(tmp / f"bowsynth-numba-cache-{os.getuid()}")
        assert "BowsynthWarning" in r.stderr and "numba cannot write its cache" in r.stderr
        assert stat.S_IMODE(os.stat(where).st_mode) == 0o700
        # a folder of that name that is not private is never used
        shutil.rmtree(where)
        os.mkdir(where)
        os.chmod(where, 0o777)
        r = _import(site, env)
        assert r.returncode == 0 and r.stdout.split()[0] == "False", r.stderr
        # no temporary folder at all: no cache, still importable, with a notice
        r = _import(site, env, no_tmp=True)
        assert r.returncode == 0, r.stderr
        assert r.stdout.split()[0] == "False" and "compiled on every start" in r.stderr
    finally:
        for d, dirs, files in os.walk(base):
            os.chmod(d, 0o755)
        shutil.rmtree(base, ignore_errors=True)


def test_a_preset_with_beta_1e_308_plays(tmp_path):
    p = tmp_path / "b.toml"
    p.write_text((ROOT / "presets" / "paper_gamma10.toml").read_text()
                 .replace("beta = 0.1", "beta = 1e-308").replace("Gamma = 10.0", "Gamma = 0.0"))
    for model in ("exact", "rom"):
        y = bowsynth.render(str(p), 0.05, model=model)
        assert y.size == 2400 and np.all(np.isfinite(y)) and 0.85 < np.max(np.abs(y)) < 0.9


def test_normalising_a_subnormal_peak_does_not_overflow(tmp_path):
    # found by benchmarks/fuzz.py: a bow speed of 1e-308 m/s gives a peak of ~1e-320
    p = tmp_path / "slow.toml"
    p.write_text((ROOT / "presets" / "violin_d.toml").read_text()
                 .replace("speed_m_s = 0.2", "speed_m_s = 1e-308"))
    with pytest.warns(bowsynth.BowsynthWarning, match="nearly silent"):
        y = bowsynth.render(str(p), 0.002)
    assert np.all(np.isfinite(y)) and 0.85 < np.max(np.abs(y)) < 0.9


def test_an_error_raised_from_a_ctrl_c_is_an_interrupt(capsys, monkeypatch):
    """numpy re-raises a Ctrl-C during its import as an ImportError: still status 130."""
    import bowsynth.cli as cli

    def broken_import(argv):
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt:
            raise ImportError("IMPORTANT: PLEASE READ THIS FOR ADVICE ...")
    monkeypatch.setattr(cli, "_run", broken_import)
    assert cli.main(["render"]) == 130
    assert capsys.readouterr().err == "bowsynth: interrupted\n"
