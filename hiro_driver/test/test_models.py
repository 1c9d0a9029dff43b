"""Unit tests of calibration, the potentiometer model and the plant (pure)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from hiro_driver.calibrate import fit_joint
from hiro_driver.calibration import Calibration, nominal_calibration
from hiro_driver.errors import ConfigError
from hiro_driver.plant import HandPlant, PlantParams, apply_deadband
from hiro_driver.sensor_model import PotentiometerModel, SensorParams

N = 15
INSTALLED = Path(__file__).parents[1] / "config" / "calibration.yaml"


def test_installed_calibration_is_the_nominal_mounting() -> None:
    cal = Calibration.load(INSTALLED)
    ref = nominal_calibration()
    np.testing.assert_array_equal(cal.offset, ref.offset)
    np.testing.assert_allclose(cal.scale, ref.scale)
    assert set(cal.sign) == {-1.0, 1.0}


def test_calibration_round_trip_and_inverse(tmp_path: Path) -> None:
    cal = nominal_calibration()
    q = np.linspace(-0.3, 1.5, N)
    np.testing.assert_allclose(cal.to_radians(cal.to_counts(q)), q)
    cal.save(tmp_path / "c.yaml")
    again = Calibration.load(tmp_path / "c.yaml")
    np.testing.assert_allclose(again.to_radians(1000.0 * np.ones(N)), cal.to_radians(1000.0 * np.ones(N)))


@pytest.mark.parametrize(
    "edit,match",
    [
        (lambda d: d["hiro_calibration"]["joints"].pop("index_pip"), "missing joints"),
        (lambda d: d["hiro_calibration"]["joints"].update(bogus={}), "unknown joints"),
        (lambda d: d["hiro_calibration"]["joints"]["index_pip"].update(sign=0), "sign"),
        (lambda d: d["hiro_calibration"]["joints"]["index_pip"].update(scale=-1.0), "scale"),
        (lambda d: d["hiro_calibration"].update(version=7), "version"),
    ],
)
def test_bad_calibration_files_are_rejected(edit, match: str) -> None:
    data = nominal_calibration().to_dict()
    edit(data)
    with pytest.raises(ConfigError, match=match):
        Calibration.from_dict(data)


def test_calibration_unreadable_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="cannot read"):
        Calibration.load(tmp_path / "missing.yaml")


def test_potentiometer_quantisation_noise_and_clipping() -> None:
    cal = nominal_calibration()
    exact = PotentiometerModel(cal, SensorParams(noise_counts=0.0))
    q = np.linspace(0.0, 1.0, N)
    counts = exact.read(q)
    assert counts.dtype == np.uint16
    err = cal.to_radians(counts) - q
    assert np.max(np.abs(err)) <= 0.5 * cal.scale[0] + 1e-12  # half an LSB
    noisy = PotentiometerModel(cal, SensorParams(noise_counts=2.0), seed=3)
    samples = np.array([noisy.read(q) for _ in range(4000)], dtype=float)
    assert np.std(samples, axis=0) == pytest.approx(np.full(N, 2.0), rel=0.1)
    assert np.all(exact.read(np.full(N, 100.0)) <= 4095)


def test_deadband() -> None:
    np.testing.assert_allclose(apply_deadband([0.02, -0.02, 1.0, -1.0, 0.515], 0.03), [0, 0, 1, -1, 0.5])


def test_plant_spring_return_limits_and_first_order_speed() -> None:
    p = PlantParams()
    plant = HandPlant(p)
    plant.step(np.full(N, 1.0), 0.01)
    # first-order motor: after 10 ms (tau 20 ms) about 1 - e^-0.5 of the no-load speed
    assert plant.v[1] == pytest.approx(np.asarray(p.v_max)[1] * (1 - math.exp(-0.5)), rel=0.1)
    plant.step(np.full(N, 1.0), 3.0)
    np.testing.assert_allclose(plant.q, p.limits.upper)  # stops at the upper limit
    # at duty 0 the springs back-drive the motors against their back-EMF: first order with
    # time constant 1 / (v_max * k_spring) (24 s for a PIP); six of them bring it home
    slowest = float(np.max(1.0 / (np.asarray(p.v_max) * np.asarray(p.k_spring))))
    plant.step(np.zeros(N), 6.0 * slowest)
    assert np.all(np.abs(plant.q - p.limits.clip(np.zeros(N))) < 0.05)  # springs return it
    plant.step(np.full(N, 0.02), 1.0)  # inside the deadband: nothing moves
    assert np.all(np.abs(plant.v) < 1e-6) or np.all(plant.q <= 0.05)


def test_plant_wearer_and_jam() -> None:
    plant = HandPlant()
    w = np.full(N, np.nan)
    w[5] = 0.8
    plant.step(np.zeros(N), 0.5, wearer=w)
    assert plant.q[5] == pytest.approx(0.8, abs=0.01)
    plant.jammed[4] = True
    plant.step(np.full(N, 1.0), 0.5)
    assert plant.q[4] == 0.0 and plant.q[7] > 0.5


def test_fit_joint_recovers_a_mounting() -> None:
    true = Calibration(np.full(N, 3000.0), np.full(N, 0.0015), -np.ones(N))
    lower, upper = 0.0, math.pi / 2
    q = np.concatenate([np.zeros(50), np.linspace(0, upper, 200), np.linspace(upper, 0, 200)])
    adc = np.rint(true.to_counts(np.tile(q[:, None], N))[:, 0])
    offset, scale, sign = fit_joint(adc, 50, lower, upper)
    assert (offset, sign) == (3000.0, -1.0)
    assert scale == pytest.approx(0.0015, rel=0.01)
    with pytest.raises(ConfigError, match="moved only"):
        fit_joint(np.full(300, 2000.0), 50, lower, upper)


def test_tracking_metrics() -> None:
    from hiro_driver.tracking import sine_metrics, step_metrics

    t = np.linspace(0, 5, 1001)
    y = 1.0 - np.exp(-t / 0.5)
    m = step_metrics(t, y, 0.0, 1.0)
    assert m["overshoot_pct"] == 0.0 and m["steady_error_deg"] < 0.1
    assert m["settling_time_s"] == pytest.approx(-0.5 * math.log(math.radians(2.0)), abs=0.01)
    y2 = 1.0 + 0.2 * np.exp(-t) * np.sin(5 * t)
    assert step_metrics(t, y2, 0.0, 1.0)["overshoot_pct"] > 10
    s = sine_metrics(t, 0.5 + 0.3 * np.sin(2 * math.pi * 0.5 * (t - 0.1)), 0.5, 0.3, 0.5)
    assert s["lag_s"] == pytest.approx(0.1, abs=0.006) and s["rms_error_after_lag_deg"] < 0.5
    with pytest.raises(ValueError):
        step_metrics(t, y, 1.0, 1.0)
