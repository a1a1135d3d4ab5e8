"""``digsite trees validate|show|nodes-model``: exit codes, messages, no tracebacks."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

from app.cli import main
from trees.library import LIBRARY_DIR, library_files
from trees.xml_parse import parse_xml

BAD = """\
<root BTCPP_format="4">
  <BehaviorTree ID="T">
    <Sequence>
      <Dgi/>
      <BaseMove route_pont="1"/>
    </Sequence>
  </BehaviorTree>
</root>
"""


@pytest.fixture
def bad_file(tmp_path):
    path = tmp_path / "bad.xml"
    path.write_text(BAD, encoding="utf-8")
    return path


def test_validate_the_library_exits_zero(capsys):
    assert main(["trees", "validate", *map(str, library_files())]) == 0
    out = capsys.readouterr().out
    assert out.count("\nok ") + out.startswith("ok ") == len(library_files())
    assert "Trench (31 nodes)" in out


def test_validate_reports_every_error_with_file_line_and_exits_two(bad_file, capsys):
    good = LIBRARY_DIR / "pile.xml"
    assert main(["trees", "validate", str(bad_file), str(good)]) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert lines[0].startswith(f"digsite: error: {bad_file}:4: unknown node 'Dgi'")
    assert lines[1].startswith(f"digsite: error: {bad_file}:5: route_pont: BaseMove has no port")
    assert "did you mean 'route_point'" in lines[1]
    assert f"ok {good}" in captured.out


def test_validate_warns_about_a_missing_format(tmp_path, capsys):
    path = tmp_path / "old.xml"
    path.write_text('<root><BehaviorTree ID="T"><AlwaysSuccess/></BehaviorTree></root>')
    assert main(["trees", "validate", str(path)]) == 0
    assert "warning" in capsys.readouterr().err


def test_show_prints_ascii_and_writes_dot_and_png(tmp_path, capsys):
    dot, png = tmp_path / "t.dot", tmp_path / "t.png"
    code = main(
        [
            "trees",
            "show",
            str(LIBRARY_DIR / "truck_loading.xml"),
            "--dot",
            str(dot),
            "--png",
            str(png),
        ]
    )
    assert code == 0
    out = capsys.readouterr().out
    assert out.startswith('ReactiveSequence "truck loading"\n├── EStopClear\n')
    assert "WaitForTruck timeout_s=600 truck={truck}" in out
    assert dot.read_text().startswith('digraph "LoadTrucks"')
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000


def test_show_picks_a_tree_by_id(capsys):
    assert (
        main(["trees", "show", str(LIBRARY_DIR / "common.xml"), "--tree", "DigWithRecovery"]) == 0
    )
    assert 'RecoveryNode "dig" number_of_retries=3' in capsys.readouterr().out
    assert main(["trees", "show", str(LIBRARY_DIR / "common.xml"), "--tree", "Nope"]) == 2


def test_nodes_model_to_stdout_and_file(tmp_path, capsys):
    assert main(["trees", "nodes-model"]) == 0
    text = capsys.readouterr().out
    ids = {e.attrs["ID"] for e in parse_xml(text, "m.xml").children[0].children}
    assert {"Dig", "BaseMove", "RecoveryNode"} <= ids
    out = tmp_path / "palette.xml"
    assert main(["trees", "nodes-model", "-o", str(out)]) == 0
    assert out.read_text() == text
    assert main(["trees", "validate", str(out)]) == 0  # the palette is a valid tree file
    assert capsys.readouterr().out.endswith(f"ok {out}: a TreeNodesModel, no trees\n")


def test_the_installed_command_never_shows_a_traceback(bad_file, tmp_path):
    bomb = tmp_path / "bomb.xml"
    bomb.write_text(
        textwrap.dedent("""\
        <?xml version="1.0"?>
        <!DOCTYPE r [<!ENTITY a "aaaa"><!ENTITY b "&a;&a;&a;&a;">]>
        <root BTCPP_format="4"><BehaviorTree><Dump subtask="&b;"/></BehaviorTree></root>""")
    )
    for args in (
        ["validate", str(bad_file), str(bomb)],
        ["show", str(tmp_path / "none.xml")],
        ["show", str(bad_file)],
    ):
        proc = subprocess.run(
            [sys.executable, "-m", "app.cli", "trees", *args],
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert proc.returncode == 2, proc.stderr
        assert "Traceback" not in proc.stderr and "digsite: error:" in proc.stderr
