"""The machine's limit (skills/cycle_limit.py), checked against closed-form motion times."""

from __future__ import annotations

import math

import numpy as np
import pytest

from skills.catalogue import load_catalogue
from skills.cycle_limit import cycle_limit, rest_to_rest_s
from skills.machine_model import JOINTS

MODELS = list(load_catalogue().values())


def bang_bang_s(distance: float, rate: float, accel: float) -> float:
    """Minimum rest-to-rest time of one joint: triangular, or trapezoidal once it reaches rate."""
    d = abs(distance)
    if d <= rate * rate / accel:
        return 2.0 * math.sqrt(d / accel)
    return d / rate + rate / accel


@pytest.mark.parametrize("model", MODELS, ids=lambda m: m.name)
def test_a_synchronised_move_takes_the_slowest_joints_own_minimum(model) -> None:
    q0 = np.array([0.0, 0.2, -1.5, -2.0])
    q1 = np.array([math.pi / 2, 0.6, -1.0, -0.8])
    expected = max(
        bang_bang_s(b - a, model.joint(n).rate_rad_s, model.joint(n).accel_rad_s2)
        for n, a, b in zip(JOINTS, q0, q1, strict=True)
    )
    assert rest_to_rest_s(model, q0, q1) == pytest.approx(expected, rel=1e-6)


@pytest.mark.parametrize("model", MODELS, ids=lambda m: m.name)
@pytest.mark.parametrize("target", ["truck", "spoil"])
def test_cycle_fills_the_bucket_and_swings_at_least_as_long_as_the_swing_alone(model, target):
    c = cycle_limit(model, target=target)
    assert c.fill_ratio == pytest.approx(1.0)
    assert model.bucket_width_m * c.layer_m * c.drag_m == pytest.approx(model.bucket_heaped_m3)
    swing = model.joint("swing")
    alone = bang_bang_s(math.pi / 2, swing.rate_rad_s, swing.accel_rad_s2)
    assert c.lift_swing_dump_s >= alone - 1e-9 and c.return_s >= alone - 1e-9
    assert c.dig_s > 0 and c.total_s == pytest.approx(c.dig_s + c.lift_swing_dump_s + c.return_s)


def test_a_wider_swing_takes_longer() -> None:
    model = load_catalogue()["cat-365cl"]
    times = [cycle_limit(model, swing_rad=math.radians(a)).total_s for a in (45, 90, 135, 180)]
    assert times == sorted(times) and times[0] < times[-1]


def test_a_thin_layer_cannot_fill_the_bucket_within_the_band() -> None:
    model = load_catalogue()["cat-365cl"]
    c = cycle_limit(model, layer_m=0.1)
    assert c.drag_m == pytest.approx(model.r_max_m - model.r_min_m) and c.fill_ratio < 0.5
