"""Task files: parsed into frozen dataclasses; every bad field gets one clear message."""

from __future__ import annotations

import math
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from base.errors import TaskFileError
from base.tasks import DumpMode, EndMode
from executive.kinds import load_task, parse_task_text

PILE = textwrap.dedent("""\
    kind: pile
    machine: xcmg-xe490dk
    zone:
      corner_m: [0.0, -2.8]
      heading_deg: 0.0
      length_m: 8.0
      width_m: 5.6
    material_top_m: 0.5
    goal_height_m: 0.0
    dump:
      mode: truck
    end_condition:
      mode: regular
      margin_m: 0.1
    """)


def test_examples_parse():
    for name, kind in (
        ("paper_trench", "trench"),
        ("paper_pile", "pile"),
        ("paper_large_pile", "pile"),
        ("paper_large_pile_sim", "large_pile"),
    ):
        task = load_task(f"examples/{name}.yaml")
        assert task.kind == kind


def test_pile_corner_convention():
    task = parse_task_text(PILE)
    # origin = middle of the start edge; the corner is its right-hand end
    assert (task.zone.origin_x, task.zone.origin_y) == pytest.approx((0.0, 0.0))
    assert task.dump.mode is DumpMode.TRUCK and task.end.mode is EndMode.REGULAR
    centre = parse_task_text(PILE.replace("corner_m: [0.0, -2.8]", "centre_m: [4.0, 0.0]"))
    assert (centre.zone.origin_x, centre.zone.origin_y) == pytest.approx((0.0, 0.0))


@pytest.mark.parametrize(
    ("edit", "field", "needle"),
    [
        (("length_m: 8.0", "lenght_m: 8.0"), "zone.lenght_m", "did you mean 'length_m'"),
        (("length_m: 8.0", "length_m: -8.0"), "zone.length_m", "must be positive"),
        (("length_m: 8.0", "length_m: .nan"), "zone.length_m", "finite"),
        (("length_m: 8.0", "length_m: eight"), "zone.length_m", "expected a number"),
        (("  width_m: 5.6\n", ""), "zone", "missing required field 'zone.width_m'"),
        (("mode: truck", "mode: lorry"), "dump.mode", "valid: fixed, floating, truck"),
        (("mode: regular", "mode: strict"), "end_condition.mode", "rigid, regular, loose"),
        (
            ("kind: pile", "kind: heap"),
            "kind",
            "valid: backfill, grade, large_pile, pile, pit, trench",
        ),
        (("material_top_m: 0.5", "material_top_m: -0.5"), "material_top_m", "above the goal"),
        (("corner_m: [0.0, -2.8]", "corner_m: [0.0]"), "zone.corner_m", "list of 2 numbers"),
    ],
)
def test_bad_fields_are_named(edit, field, needle):
    text = PILE.replace(*edit)
    with pytest.raises(TaskFileError) as err:
        parse_task_text(text, "task.yaml")
    msg = str(err.value)
    assert msg.startswith("task.yaml:") and f"{field}:" in msg and needle in msg, msg
    assert err.value.line is not None


def test_both_corner_and_centre_rejected():
    with pytest.raises(TaskFileError, match="exactly one of corner_m, centre_m"):
        parse_task_text(PILE.replace("heading_deg: 0.0", "heading_deg: 0.0\n  centre_m: [1, 1]"))


def test_yaml_syntax_error_has_line():
    with pytest.raises(TaskFileError, match=r"t.yaml:4: invalid YAML: .* started at line 3"):
        parse_task_text("kind: pile\nzone:\n  - [unclosed\n", "t.yaml")


def test_units_in_degrees_become_radians():
    task = parse_task_text(PILE.replace("heading_deg: 0.0", "heading_deg: 90.0"))
    assert task.zone.heading_rad == pytest.approx(math.pi / 2)


TRENCH_TEXT = Path("examples/paper_trench.yaml").read_text()


def _cli(*args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "app.cli", *args], capture_output=True, text=True, cwd=cwd
    )


def test_cli_bad_task_exits_2_without_traceback(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(PILE.replace("width_m: 5.6", "width_m: 0"))
    res = _cli("plan", str(bad))
    assert res.returncode == 2
    assert "Traceback" not in res.stderr and "zone.width_m" in res.stderr and str(bad) in res.stderr


def test_cli_unknown_machine_lists_valid(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(PILE.replace("xcmg-xe490dk", "xcmg-xe490"))
    res = _cli("plan", str(bad))
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert "did you mean 'xcmg-xe490dk'" in res.stderr and "cat-365cl" in res.stderr


def test_cli_unworkable_zone(tmp_path):
    trench = tmp_path / "t.yaml"
    trench.write_text(TRENCH_TEXT.replace("width_m: 1.5", "width_m: 0.5"))
    res = _cli("plan", str(trench))
    assert res.returncode == 2 and "narrower than" in res.stderr and "width_m" in res.stderr
    deep = tmp_path / "d.yaml"
    deep.write_text(TRENCH_TEXT.replace("depth_m: 2.0", "depth_m: 9.0"))
    res = _cli("plan", str(deep))
    assert res.returncode == 2 and "depth_m" in res.stderr and "Traceback" not in res.stderr
