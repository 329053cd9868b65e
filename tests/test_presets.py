"""Presets: every bundled file loads, the physical -> dimensionless conversion is
the one of DESIGN.md section 1 (recomputed here), bad files give one-line
InputFileErrors naming the file, the key and the valid range."""
import math

import numpy as np
import pytest

from bowsynth.errors import InputFileError
from bowsynth.presets import find_preset, load_preset, preset_from_dict, preset_names

INSTRUMENTS = ["violin_e", "violin_a", "violin_d", "violin_g", "viola_c", "cello_a", "cello_c", "bass_e"]
PAPER = ["paper_linear", "paper_gamma10", "paper_gamma20", "paper_linear_vw", "paper_gamma10_vw",
         "paper_gamma20_vw"]
NOTES = {"violin_e": 659.2551138257398, "violin_a": 440.0, "violin_d": 293.6647679174076,
         "violin_g": 195.99771799087463, "viola_c": 130.8127826502993, "cello_a": 220.0,
         "cello_c": 65.40639132514966, "bass_e": 41.20344461410875, "default": 220.0}


def test_bundled_presets_present_and_valid():
    names = preset_names()
    assert names[0] == "default"
    for n in ["default"] + INSTRUMENTS + PAPER:
        assert n in names
    for n in names:
        p = load_preset(n)
        assert p.description and "\n" not in p.description
        assert p.model in ("exact", "rom")


@pytest.mark.parametrize("name", INSTRUMENTS + ["default"])
def test_instrument_conversion(name):
    p = load_preset(name)
    s, b, f = p.physical["string"], p.physical["bow"], p.physical["friction"]
    c = math.sqrt(s["tension_N"] / s["linear_density_kg_m"])
    assert p.kind == "instrument" and not p.paper
    assert p.c == pytest.approx(c, rel=1e-12)
    assert p.f0_hz == pytest.approx(c / (2 * s["length_m"]), rel=1e-12)
    assert p.f0_hz == pytest.approx(NOTES[name], abs=1e-3 * NOTES[name] / 1731)   # < 1e-3 cent
    q = p.params
    assert q["mu"] == pytest.approx(f["static"] * b["force_N"] / s["tension_N"], rel=1e-12)
    assert q["v0"] == pytest.approx(b["speed_m_s"] / c, rel=1e-12)
    assert q["xi"] == pytest.approx(b["bridge_distance_m"] / s["length_m"], rel=1e-12)
    assert q["beta"] == pytest.approx(1 / (2 * s["Q"]), rel=1e-12)
    assert q["Gamma"] == pytest.approx(s["EA_N"] / s["tension_N"], rel=1e-12)
    assert q["friction"]["ratio"] == pytest.approx(f["dynamic"] / f["static"], rel=1e-12)
    assert q["friction"]["vc"] == pytest.approx(f["vc_m_s"] / c, rel=1e-12)
    # the physical sizes of DESIGN.md section 1: tiny mu and v0, v0/mu of order 0.1
    assert 1e-3 < q["mu"] < 0.05 and 1e-4 < q["v0"] < 5e-3
    # the exact model is the linear string
    assert p.engine_params("exact")["Gamma"] == 0.0
    assert p.engine_params("rom")["Gamma"] == q["Gamma"]


@pytest.mark.parametrize("name", PAPER)
def test_paper_presets(name):
    p = load_preset(name)
    q = p.params
    assert p.paper and p.kind == "dimensionless" and p.body == "none"
    assert (q["mu"], q["beta"]) == (1.0, 0.1)
    assert q["xi"] == pytest.approx(math.sqrt(2) / 2, rel=1e-15)
    assert q["Gamma"] in (0.0, 10.0, 20.0)
    assert (q["Gamma"] > 0) == (p.model == "rom")
    assert (q["friction"] == "coulomb") == (not name.endswith("_vw"))


def test_homogeneity_of_the_linear_string():
    # the reason physical mu ~ 0.005 needs no special treatment: scaling v0, mu, vc by k
    # scales the motion by k (linear string, these friction laws)
    from bowsynth.engine import simulate
    p = dict(mu=0.6, v0=0.05, xi=0.125, beta=0.005,
             friction={"law": "hyperbolic", "ratio": 0.5, "vc": 0.015})
    k = 0.01
    q = dict(p, mu=p["mu"] * k, v0=p["v0"] * k, friction=dict(p["friction"], vc=0.015 * k))
    a = simulate("exact", p, 40.0, dt=1 / 100)
    b = simulate("exact", q, 40.0, dt=1 / 100)
    assert len(a.events) == len(b.events) > 20
    np.testing.assert_allclose(b.signals["bridge_force"], k * a.signals["bridge_force"],
                               rtol=0, atol=1e-9 * k)


def test_find_by_path(tmp_path):
    src = find_preset("cello_a")
    dst = tmp_path / "mine.toml"
    dst.write_bytes(src.read_bytes())
    p = load_preset(str(dst))
    assert p.name == "mine" and p.f0_hz == pytest.approx(220.0)


GOOD = find_preset("cello_a").read_text()


def _bad(tmp_path, text):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(InputFileError) as e:
        load_preset(str(f))
    msg = str(e.value)
    assert "\n" not in msg and str(f) in msg
    return msg


@pytest.mark.parametrize("edit, words", [
    (("force_N = 1.19", "force_N = 1.19\nforce_lbs = 3"), ["bow.force_lbs", "unknown"]),
    (("kind = \"instrument\"", "kind = \"instrument\"\ncolour = \"red\""), ["colour", "unknown"]),
    (("tension_N = 160.0\n", ""), ["missing", "string.tension_N", "(0.1, 5000]"]),
    (("force_N = 1.19", "force_N = \"strong\""), ["bow.force_N", "must be a number", "(0, 50]"]),
    (("force_N = 1.19", "force_N = -1.0"), ["bow.force_N", "-1.0", "(0, 50]"]),
    (("Q = 100.0", "Q = 0.1"), ["string.Q", "(0.5, 1e+06]"]),
    (("Q = 100.0", "Q = 100.0\nbeta = 0.01"), ["exactly one of Q"]),
    (("bridge_distance_m = 0.0862", "bridge_distance_m = 0.9"), ["bridge_distance_m", "length_m"]),
    (("law = \"hyperbolic\"", "law = \"sticky\""), ["friction.law", "'coulomb'"]),
    (("vc_m_s = 0.045", ""), ["missing", "friction.vc_m_s"]),
    (("dynamic = 0.4", "dynamic = 0.9"), ["friction.dynamic", "static"]),
    (("model = \"exact\"", "model = \"waveguide\""), ["model", "'exact'"]),
    (("schema_version = 1", "schema_version = 2"), ["schema_version"]),
    (("[gesture]", "[gestures]"), ["[gestures]", "unknown table"]),
    (("length_m = 0.69", "length_m = [0.69]"), ["string.length_m", "must be a number"]),
])
def test_bad_instrument_preset(tmp_path, edit, words):
    old, new = edit
    assert old in GOOD
    msg = _bad(tmp_path, GOOD.replace(old, new, 1))
    for w in words:
        assert w in msg, (w, msg)


def test_bad_files(tmp_path):
    assert "not valid TOML" in _bad(tmp_path, "kind = \n")
    assert "missing key kind" in _bad(tmp_path, "schema_version = 1\n")
    with pytest.raises(InputFileError, match="not found; known: default"):
        load_preset("no_such_preset")
    with pytest.raises(InputFileError, match="not found"):
        load_preset(str(tmp_path / "nothing.toml"))


def test_dimensionless_checks():
    base = {"schema_version": 1, "description": "x", "kind": "dimensionless", "f0_hz": 220.0,
            "model": "exact", "string": {"beta": 0.1, "Gamma": 10.0},
            "bow": {"mu": 1.0, "v0": 0.1, "xi": 0.5}, "friction": {"law": "coulomb"}}
    # the exact model plays a dimensionless preset's Kirchhoff-Carrier string as given
    assert preset_from_dict(base, path="p.toml").engine_params()["Gamma"] == 10.0
    ok = dict(base, model="rom")
    assert preset_from_dict(ok).params["Gamma"] == 10.0
    bad = dict(ok, bow={"mu": 1.0, "v0": 0.1, "xi": 1.0})
    with pytest.raises(InputFileError, match=r"bow.xi = 1.0 is outside the valid range \(0, 1\)"):
        preset_from_dict(bad, path="p.toml")
    bad = dict(ok, friction={"law": "hyperbolic", "ratio": 0.5})
    with pytest.raises(InputFileError, match="friction.vc"):
        preset_from_dict(bad, path="p.toml")
