"""Machine catalogue: bundled models load, user models drop in, bad figures are named."""

from __future__ import annotations

import pytest

from base.errors import MachineModelError
from skills.catalogue import BUNDLED_DIR, get_machine, load_catalogue, load_machine
from skills.kinematics import reach_interval


def test_bundled_models(catalogue):
    assert {"xcmg-xe490dk", "cat-365cl", "cat-320"} <= set(catalogue)
    assert catalogue["xcmg-xe490dk"].mass_t == 36.6 and catalogue["cat-365cl"].mass_t == 67.0
    assert 18 <= catalogue["cat-320"].mass_t <= 25
    for m in catalogue.values():
        for depth in (0.0, m.typical_dig_depth_m):
            lo, hi = reach_interval(m, -depth)
            assert lo <= m.r_min_m < m.r_max_m <= hi
        # every figure is sourced or marked as an estimate
        assert m.sources or m.estimates


def _copy(tmp_path, **repl):
    text = (BUNDLED_DIR / "cat-320.yaml").read_text()
    for old, new in repl.items():
        assert old in text
        text = text.replace(old, new)
    path = tmp_path / "m.yaml"
    path.write_text(text.replace("name: cat-320", "name: my-320"))
    return path


def test_user_model_directory(tmp_path, monkeypatch):
    _copy(tmp_path)
    assert "my-320" in load_catalogue([tmp_path])
    monkeypatch.setenv("DIGSITE_MACHINES", str(tmp_path))
    assert get_machine("my-320").name == "my-320"


def test_unreachable_band_names_the_figure(tmp_path):
    path = _copy(tmp_path, **{"r_max_m: {value: 7.0": "r_max_m: {value: 12.0"})
    with pytest.raises(MachineModelError, match=r"band.r_max_m: 12.0 m is beyond the arm's reach"):
        load_machine(path)


def test_bad_joint_range_and_unknown_field(tmp_path):
    path = _copy(tmp_path, **{"range_deg: {value: [-50, 62]": "range_deg: {value: [62, -50]"})
    with pytest.raises(MachineModelError, match=r"joints.boom.range_deg: lower bound"):
        load_machine(path)
    path = _copy(tmp_path, **{"  boom_m:": "  bom_m:"})
    with pytest.raises(
        MachineModelError, match=r"arm.bom_m: unknown field 'bom_m'; did you mean 'boom_m'"
    ):
        load_machine(path)


def test_unknown_machine_suggests(catalogue):
    with pytest.raises(MachineModelError, match="did you mean 'cat-320'"):
        get_machine("cat-321")
