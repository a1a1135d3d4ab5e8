"""The generated URDF (skills/urdf.py), read by urchin, an independent URDF parser with its own
forward kinematics: the teeth frame must be where digsite's kinematics puts the teeth."""

from __future__ import annotations

import numpy as np
import pytest
import urchin

from skills.catalogue import load_catalogue
from skills.kinematics import forward
from skills.machine_model import JOINTS
from skills.urdf import urdf

MODELS = list(load_catalogue().values())


@pytest.mark.parametrize("model", MODELS, ids=lambda m: m.name)
def test_urdf_parses_with_the_four_arm_joints_and_their_limits(model, tmp_path) -> None:
    path = tmp_path / "m.urdf"
    path.write_text(urdf(model))
    robot = urchin.URDF.load(str(path))
    assert [j.name for j in robot.actuated_joints] == list(JOINTS)
    for joint in robot.actuated_joints:
        lim = model.joint(joint.name)
        assert joint.limit.lower == pytest.approx(lim.lo_rad)
        assert joint.limit.upper == pytest.approx(lim.hi_rad)
        assert joint.limit.velocity == pytest.approx(lim.rate_rad_s)


@pytest.mark.parametrize("model", MODELS, ids=lambda m: m.name)
def test_urdf_teeth_frame_matches_the_kinematics(model, tmp_path) -> None:
    path = tmp_path / "m.urdf"
    path.write_text(urdf(model))
    robot = urchin.URDF.load(str(path))
    rng = np.random.default_rng(7)
    limits = [model.joint(n) for n in JOINTS]
    for _ in range(25):
        q = [rng.uniform(lim.lo_rad, lim.hi_rad) for lim in limits]
        fk = robot.link_fk(cfg=dict(zip(JOINTS, q, strict=True)), link="teeth")
        np.testing.assert_allclose(fk[:3, 3], forward(model, q).teeth, atol=1e-9)
