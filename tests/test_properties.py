"""Property-based tests (hypothesis): random valid parameters and control curves give
finite audio that does not depend on the block size; random structural and byte-level
mutations of presets and control files give a result or a BowsynthError, never another
exception.  Few examples here (the suite stays fast); benchmarks/fuzz.py runs thousands."""
import random

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from bowsynth.engine import simulate
from mutate import (CONTROL_JSON, CONTROL_TOML, PRESETS, check_control_file, check_midi_file,
                    check_preset_file, midi_seed_file, mutate_bytes, mutate_structure)

FAST = settings(max_examples=20, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])

laws = st.one_of(st.just("coulomb"),
                 st.fixed_dictionaries({"law": st.sampled_from(["hyperbolic", "exponential"]),
                                        "ratio": st.floats(0.0, 1.0),
                                        "vc": st.floats(1e-3, 0.5)}))


@st.composite
def runs(draw):
    model = draw(st.sampled_from(["exact", "rom"]))
    dt = draw(st.floats(0.005, 0.015))          # with xi in [0.15, 0.85]: delays >= 6 samples
    p = {"mu": draw(st.floats(0.05, 3.0)), "v0": draw(st.floats(-0.4, 0.4)),
         "xi": draw(st.floats(0.15, 0.85)), "beta": draw(st.sampled_from([0.0, 1e-300]) |
                                                        st.floats(1e-6, 0.3)),
         "Gamma": draw(st.sampled_from([0.0]) | st.floats(0.0, 1.0)), "friction": draw(laws)}
    n = draw(st.integers(20, 200))
    knots = draw(st.lists(st.floats(-0.4, 0.4), min_size=2, max_size=6))
    v0 = np.interp(np.linspace(0, 1, n), np.linspace(0, 1, len(knots)), knots)
    mu = np.interp(np.linspace(0, 1, n), [0, 1], [p["mu"], draw(st.floats(0.0, 3.0))])
    xi = np.interp(np.linspace(0, 1, n), [0, 1], [p["xi"], draw(st.floats(0.15, 0.85))])
    glide = dt * 2.0 ** (draw(st.floats(-7.0, 7.0)) / 12 * np.linspace(0, 1, n))   # a fifth
    return model, p, dt, n, {"v0": v0, "mu": mu, "xi": xi, "dt": glide}, draw(st.integers(1, 64))


@FAST
@given(runs())
def test_random_valid_runs_are_finite_and_independent_of_the_block_size(run):
    model, p, dt, n, controls, block = run
    a = simulate(model, p, n * dt, dt=dt, controls=controls)
    b = simulate(model, p, n * dt, dt=dt, controls=controls, block_size=block)
    for name, x in a.signals.items():
        assert x.size == n and np.all(np.isfinite(x))
        assert np.array_equal(x, b.signals[name]), name
    assert np.array_equal(a.events["time"], b.events["time"])


@FAST
@given(st.sampled_from(PRESETS), st.integers(0, 2 ** 32 - 1), st.booleans())
def test_mutated_presets_load_or_fail_cleanly(tmp_path_factory, preset, seed, bytewise):
    rng = random.Random(seed)
    text = preset.read_text()
    data = mutate_bytes(text.encode(), rng) if bytewise else mutate_structure(text, rng).encode()
    path = tmp_path_factory.mktemp("p") / "mutant.toml"
    path.write_bytes(data)
    assert check_preset_file(path) in ("ok", "load-error", "render-error")


@FAST
@given(st.booleans(), st.integers(0, 2 ** 32 - 1), st.booleans())
def test_mutated_control_files_load_or_fail_cleanly(tmp_path_factory, as_json, seed, bytewise):
    rng = random.Random(seed)
    text = CONTROL_JSON if as_json else CONTROL_TOML
    data = mutate_bytes(text.encode(), rng) if bytewise else mutate_structure(text, rng, as_json).encode()
    path = tmp_path_factory.mktemp("c") / ("mutant.json" if as_json else "mutant.toml")
    path.write_bytes(data)
    assert check_control_file(path) in ("ok", "load-error", "render-error")


@FAST
@given(st.binary(max_size=300), st.sampled_from(["x.toml", "x.json"]))
def test_arbitrary_bytes_as_control_files(tmp_path_factory, data, name):
    path = tmp_path_factory.mktemp("b") / name
    path.write_bytes(data)
    assert check_control_file(path) in ("ok", "load-error", "render-error")


@FAST
@given(st.integers(0, 2 ** 32 - 1))
def test_mutated_midi_files_render_or_fail_cleanly(tmp_path_factory, seed):
    rng = random.Random(seed)
    data = mutate_bytes(midi_seed_file(), rng)
    path = tmp_path_factory.mktemp("m") / "mutant.mid"
    path.write_bytes(data)
    assert check_midi_file(path) in ("ok", "error", "long")
