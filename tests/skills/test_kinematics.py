"""Forward / closed-form inverse kinematics: the round trip, and clear errors when out of reach."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from base.errors import KinematicsError
from skills.catalogue import JOINTS, load_catalogue
from skills.kinematics import forward, inverse, planar_forward, planar_inverse

MODELS = ("cat-320", "xcmg-xe490dk", "cat-365cl")
CATALOGUE = load_catalogue()


def get_machine(name: str):  # type: ignore[no-untyped-def]
    return CATALOGUE[name]


def _joints(model_name: str) -> st.SearchStrategy[tuple[float, ...]]:
    m = get_machine(model_name)
    return st.tuples(*(st.floats(m.joint(n).lo_rad, m.joint(n).hi_rad) for n in JOINTS))


@pytest.mark.parametrize("name", MODELS)
@given(data=st.data())
def test_fk_ik_round_trip(name: str, data: st.DataObject) -> None:
    model = get_machine(name)
    q = np.array(data.draw(_joints(name)))
    pts = forward(model, q)
    radius = math.hypot(pts.teeth[0], pts.teeth[1])
    assume(radius > 0.5)  # the swing angle is defined by the teeth direction
    assume(abs(q[0]) < math.pi - 1e-6)
    q2 = inverse(model, pts.teeth, pts.pitch_rad)
    assert q2 == pytest.approx(q, abs=1e-7)
    assert forward(model, q2).teeth == pytest.approx(pts.teeth, abs=1e-9)


@given(data=st.data())
def test_planar_round_trip_vectorised(data: st.DataObject) -> None:
    model = get_machine("cat-320")
    qs = np.array(data.draw(st.lists(_joints("cat-320"), min_size=1, max_size=30)))
    r, z, p = planar_forward(model, qs[:, 1], qs[:, 2], qs[:, 3])
    boom, stick, bucket, ok = planar_inverse(model, r, z, p)
    assert ok.all()
    assert boom == pytest.approx(qs[:, 1], abs=1e-7)
    assert stick == pytest.approx(qs[:, 2], abs=1e-7)
    assert bucket == pytest.approx(qs[:, 3], abs=1e-7)


def test_unreachable_targets_raise_clear_errors() -> None:
    model = get_machine("cat-320")
    with pytest.raises(KinematicsError, match="out of reach"):
        inverse(model, (30.0, 0.0, 0.0), -math.pi / 2)
    with pytest.raises(KinematicsError, match="finite"):
        inverse(model, (float("nan"), 0.0, 0.0), -math.pi / 2)
    with pytest.raises(KinematicsError, match="outside"):
        inverse(model, (0.3, 0.0, -6.0), 0.0)
