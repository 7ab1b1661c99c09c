"""Skin models (a scenario's ``skin_models``): what a real proximity cell does to the simulated
readings — noise, dropouts, lag, quantization, a sample rate — checked against numpy's statistics
of the readings it produces, and read from a scenario with its errors at the field."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from lexstack.dsl import scenario as SC
from lexstack.dsl.errors import SourceText, SpecError
from lexstack.runtime.sensing import NO_HIT, CellEffects

DT = 0.01


def _effects(seed: int = 0, cells: int = 8, range_m: float = 0.2, **kw) -> CellEffects:
    return CellEffects(SC.SkinModel(sensor="skin", **kw), cells, range_m, DT, seed)


@settings(max_examples=25, deadline=None)
@given(st.floats(0.0005, 0.01), st.integers(0, 1000))
def test_the_noise_is_zero_mean_with_the_declared_sigma(sigma, seed):
    e = _effects(seed, cells=50, noise=sigma)
    true = np.full(50, 0.1)
    errors = np.concatenate([e.apply(true, k) - true for k in range(200)])
    assert abs(errors.mean()) < 4 * sigma / np.sqrt(errors.size)
    assert errors.std() == pytest.approx(sigma, rel=0.05)


@settings(max_examples=25, deadline=None)
@given(st.floats(0.01, 0.5), st.integers(0, 1000))
def test_dropouts_read_as_nothing_seen_at_the_declared_share(p, seed):
    e = _effects(seed, cells=40, dropout=p)
    true = np.full(40, 0.05)
    out = np.stack([e.apply(true, k) for k in range(250)])
    dropped = out == NO_HIT
    n = out.size
    assert abs(dropped.mean() - p) < 4 * np.sqrt(p * (1 - p) / n)
    assert np.all(out[~dropped] == 0.05) and e.dropouts == int(dropped.sum())


def test_a_cell_that_sees_nothing_is_not_counted_as_a_dropout():
    e = _effects(1, cells=10, dropout=0.5)
    for k in range(20):
        assert np.all(e.apply(np.full(10, NO_HIT), k) == NO_HIT)
    assert e.dropouts == 0


@pytest.mark.parametrize("lag_ticks", [0, 1, 3, 7])
def test_the_lag_delays_every_reading_by_its_ticks(lag_ticks):
    e = _effects(lag=lag_ticks * DT)
    truth = [np.full(8, 0.01 * (k + 1)) for k in range(20)]
    out = [e.apply(t, k) for k, t in enumerate(truth)]
    for k in range(20):
        np.testing.assert_array_equal(out[k], truth[max(0, k - lag_ticks)])


def test_a_sample_rate_holds_the_reading_between_samples():
    e = _effects(rate=25.0)              # every 4 ticks at 100 Hz
    out = [e.apply(np.full(8, 0.001 * k), k)[0] for k in range(12)]
    assert out == [0.0] * 4 + [0.004] * 4 + [0.008] * 4


def test_noise_never_reads_below_zero_or_beyond_the_range():
    e = _effects(3, cells=200, range_m=0.06, noise=0.02, quantization=0.001)
    for k in range(50):
        out = e.apply(np.concatenate([np.full(100, 0.005), np.full(100, 0.055)]), k)
        hits = out[out != NO_HIT]
        assert hits.min() >= 0.0 and hits.max() <= 0.06
        np.testing.assert_allclose(hits, np.round(hits / 0.001) * 0.001)


def test_the_same_seed_gives_the_same_readings_and_another_seed_others():
    def series(seed):
        e = _effects(seed, noise=0.003, dropout=0.1)
        return np.stack([e.apply(np.full(8, 0.05), k) for k in range(30)])
    np.testing.assert_array_equal(series(4), series(4))
    assert not np.array_equal(series(4), series(5))


def _scenario(text: str):
    return SC.parse_scenario(SourceText("s.yaml", "scenario: s\nduration: 1 s\n" + text))


def test_a_skin_model_is_read_with_its_units():
    s = _scenario("skin_models:\n  - {sensor: skin, noise: 3 mm, dropout: 2 %, lag: 20 ms, rate: 50 Hz}\n")
    (m,) = s.skin_models
    assert (m.sensor, m.noise, m.dropout, m.lag, m.rate) == ("skin", pytest.approx(0.003), pytest.approx(0.02),
                                                             pytest.approx(0.02), 50.0)


@pytest.mark.parametrize("line, message", [
    ("  - {sensor: skin, noise: 3 s}\n", "length"),
    ("  - {sensor: skin, dropout: 150 %}\n", "1"),
    ("  - {sensor: skin, lag: -1 ms}\n", "0"),
    ("  - {sensor: skin, nois: 1 mm}\n", "noise"),
    ("  - {sensor: skin}\n  - {sensor: skin, noise: 1 mm}\n", "has a skin model already"),
])
def test_a_bad_skin_model_is_an_error_at_its_field(line, message):
    with pytest.raises(SpecError) as err:
        _scenario("skin_models:\n" + line)
    text = str(err.value)
    assert "s.yaml:" in text and message in text, text


def test_a_skin_model_of_a_sensor_the_spec_lacks_is_refused_before_a_run(tmp_path):
    from lexstack.runtime.loading import bundled_specs_dir, prepare
    scenario = (bundled_specs_dir() / "scenarios" / "ur5-test1.yaml").read_text()
    path = tmp_path / "s.yaml"
    path.write_text(scenario + "skin_models:\n  - {sensor: skn, noise: 1 mm}\n")
    with pytest.raises(SpecError) as err:
        prepare(str(bundled_specs_dir() / "ur5_skin.stack"), str(path), (), False)
    assert "no sensor group 'skn'" in str(err.value) and "skin" in str(err.value)


def test_a_run_reports_the_true_distance_and_the_dropped_returns():
    """ur5-test1 with and without the cells' effects: the true distance is the reading without
    them, and below the noisy run's readings' minimum never by more than the noise could do."""
    import dataclasses

    from lexstack.runtime.loading import bundled_specs_dir, prepare
    from lexstack.runtime.loop import RunOptions, Simulation
    spec, scenario, robot, compiled = prepare(str(bundled_specs_dir() / "ur5_skin.stack"),
                                              str(bundled_specs_dir() / "scenarios" / "ur5-test1.yaml"), (), False)
    exact = Simulation(compiled, robot, scenario, RunOptions(clearance=False)).run().summary
    assert exact["min_true_distance_m"] == pytest.approx(exact["min_distance_m"])
    assert "skin_dropouts" not in exact
    noisy_scenario = dataclasses.replace(scenario, skin_models=(SC.SkinModel(sensor="skin", noise=0.002,
                                                                             dropout=0.05),))
    noisy = Simulation(compiled, robot, noisy_scenario, RunOptions(clearance=False)).run().summary
    assert noisy["skin_dropouts"] > 0 and noisy["skin_models"] == {"skin": "noise 2 mm, dropout 5 %, lag 0 ms"}
    assert noisy["min_true_distance_m"] != pytest.approx(noisy["min_distance_m"])
    assert noisy["min_distance_m"] >= noisy["min_true_distance_m"] - 5 * 0.002
