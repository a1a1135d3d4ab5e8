"""The bad-input campaign (issue 13): task, site, machine and tree files and CLI arguments that a
careless or hostile user could give. Every case must exit 2 with a message naming the file (or
the option) and the field, without a traceback or a hang, and leave the output directory as it
was. Cases run in-process through ``app.cli.main``; ``test_real_exit_path`` runs a few as
real processes. ``CASES`` lists them all (the figure quoted on the issue is ``len(CASES)``).
"""

from __future__ import annotations

import os
import random
import shutil
import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.robust.campaign import (
    BAD_NUMBERS,
    dump,
    field_name,
    figure_paths,
    keys,
    rename_at,
    run_cli,
    set_at,
)

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples"
TASKS = {
    "trench": EXAMPLES / "paper_trench.yaml",
    "pile": EXAMPLES / "paper_pile.yaml",
    "tiny": ROOT / "tests" / "executive" / "data" / "tiny_pile.yaml",
}
MACHINE = ROOT / "skills" / "machines" / "cat-320.yaml"
SITE = EXAMPLES / "site_default.yaml"
TREE = ROOT / "trees" / "library" / "pile.xml"


@dataclass(frozen=True)
class Case:
    id: str
    build: Callable[[Path], tuple[list[str], list[str]]]  # tmp -> (argv, expected in stderr)


CASES: list[Case] = []


def case(cid: str) -> Callable[[Callable[[Path], tuple[list[str], list[str]]]], None]:
    def register(fn: Callable[[Path], tuple[list[str], list[str]]]) -> None:
        CASES.append(Case(cid, fn))

    return register


def _out(tmp: Path) -> Path:
    """The watched output directory, with files a careless command could clobber."""
    out = tmp / "out"
    out.mkdir(exist_ok=True)
    (out / "plan.json").write_text('{"old": true}\n')
    (out / "plan.png").write_bytes(b"old picture")
    return out


def plan_argv(task: Path, tmp: Path) -> list[str]:
    out = _out(tmp)
    return ["plan", str(task), "-o", str(out / "plan.json"), "--plot", str(out / "plan.png")]


def _load(path: Path) -> Any:
    return yaml.safe_load(path.read_text(encoding="utf-8"))


# -- task files: every number made absurd, every key misspelt ---------------------------------


def _task_number_case(name: str, src: Path, path: tuple[Any, ...], label: str) -> None:
    def build(tmp: Path) -> tuple[list[str], list[str]]:
        task = tmp / "task.yaml"
        task.write_text(dump(set_at(_load(src), path, BAD_NUMBERS[label])))
        return plan_argv(task, tmp), [str(task), field_name(path)]

    case(f"task-{name}-{'.'.join(map(str, path))}={label}")(build)


def _task_key_case(name: str, src: Path, path: tuple[Any, ...]) -> None:
    def build(tmp: Path) -> tuple[list[str], list[str]]:
        task = tmp / "task.yaml"
        task.write_text(dump(rename_at(_load(src), path)))
        return plan_argv(task, tmp), [str(task), f"{path[-1]}"]

    case(f"task-{name}-rename-{'.'.join(map(str, path))}")(build)


for _name, _src in TASKS.items():
    _data = _load(_src)
    _labels = list(BAD_NUMBERS) if _name == "tiny" else ["nan", "400 digits", "1e300", "string"]
    for _path in figure_paths(_data):
        for _label in _labels:
            _task_number_case(_name, _src, _path, _label)
    for _path in keys(_data):
        if _name == "tiny":
            _task_key_case(_name, _src, _path)


def _task_text_case(cid: str, text: str | bytes, expect: list[str] | None = None) -> None:
    def build(tmp: Path) -> tuple[list[str], list[str]]:
        task = tmp / "task.yaml"
        if isinstance(text, bytes):
            task.write_bytes(text)
        else:
            task.write_text(text, encoding="utf-8")
        return plan_argv(task, tmp), [str(task), *(expect or [])]

    case(f"task-text-{cid}")(build)


_TINY = TASKS["tiny"].read_text(encoding="utf-8")
_task_text_case("latin-1", _TINY.replace("tiny pile", "tiny pilé").encode("latin-1"), ["UTF-8"])
_task_text_case("random-bytes", random.Random(13).randbytes(4096))
_task_text_case("utf-16", _TINY.encode("utf-16"))
_task_text_case("nul-byte", _TINY.replace("kind", "ki\0nd"), ["NUL"])
_task_text_case("empty", "", ["mapping"])
_task_text_case("a-list", "- 1\n- 2\n", ["mapping"])
_task_text_case("a-scalar", "just words\n", ["mapping"])
_task_text_case("syntax", "kind: [pile\n", ["YAML"])
_task_text_case("tabs", "kind:\tpile\n\tname: x\n", ["YAML"])
_task_text_case("duplicate-key", _TINY + "kind: trench\n", ["duplicate key 'kind'"])
_task_text_case("deep-nesting", "a: " + "[" * 5000 + "]" * 5000 + "\n")
_task_text_case("alias-bomb", "a: &a [x, x]\nb: &b [*a, *a]\nc: &c [*b, *b]\nd: [*c, *c]\n")
_task_text_case("5.6-MB", "# " + "x" * 5_600_000 + "\n" + _TINY, ["larger than"])
_task_text_case("5000-digit-int", _TINY.replace("length_m: 4.0", "length_m: " + "9" * 5000))
_task_text_case("bad-date", _TINY.replace("name: tiny", "name: 2001-13-45\nx: tiny"))
_task_text_case("unknown-kind", _TINY.replace("kind: pile", "kind: pyle"), ["kind", "pile"])
_task_text_case("unknown-machine", _TINY.replace("cat-320", "cat-999"), ["machine", ":4:"])
_task_text_case(
    "trench-1e7", TASKS["trench"].read_text().replace("length_m: 10.0", "length_m: 1.0e+7")
)
_task_text_case("dump-300m", _TINY.replace("[3.0, -4.8, 1.2]", "[300.0, 0.0, 1.2]"), ["point"])
_task_text_case(
    "dump-out-of-reach",
    _TINY.replace("[3.0, -4.8, 1.2]", "[14.0, 0.0, 1.2]"),
    ["dump.point_base_m", ":14:", "reach"],
)
_task_text_case("dump-on-machine", _TINY.replace("[3.0, -4.8, 1.2]", "[0.2, 0.1, 1.2]"), ["point"])
_task_text_case("top-below-goal", _TINY.replace("material_top_m: 0.3", "material_top_m: -1"))
_task_text_case("pile-100m-high", _TINY.replace("material_top_m: 0.3", "material_top_m: 100"))
_task_text_case("floating-no-points", _TINY.replace("mode: fixed", "mode: floating"))
_task_text_case("end-mode", _TINY.replace("mode: regular", "mode: strict"), ["end_condition"])
_task_text_case("columns-on-pile", _TINY + "columns: 2\n", ["columns"])
_task_text_case("sectors-0", _TINY + "sectors_per_route_point: 0\n", ["sectors_per_route_point"])
_task_text_case("sectors-huge", _TINY + f"sectors_per_route_point: {10**30}\n", ["sectors"])
_task_text_case(
    "points-1e400",
    _TINY.replace(
        "mode: fixed\n  point_base_m: [3.0, -4.8, 1.2]",
        "mode: floating\n  points_map_m: [[1" + "0" * 400 + ", 0, 0]]",
    ),
    ["points_map_m"],
)


@case("task-missing")
def _missing(tmp: Path) -> tuple[list[str], list[str]]:
    return plan_argv(tmp / "nope.yaml", tmp), ["nope.yaml", "not found"]


@case("task-directory")
def _directory(tmp: Path) -> tuple[list[str], list[str]]:
    (tmp / "d.yaml").mkdir()
    return plan_argv(tmp / "d.yaml", tmp), ["d.yaml", "directory"]


@case("task-dev-zero")
def _dev_zero(tmp: Path) -> tuple[list[str], list[str]]:
    return plan_argv(Path("/dev/zero"), tmp), ["/dev/zero"]


@case("task-fifo")
def _fifo(tmp: Path) -> tuple[list[str], list[str]]:
    os.mkfifo(tmp / "fifo.yaml")
    return plan_argv(tmp / "fifo.yaml", tmp), ["fifo.yaml", "regular file"]


# -- machine files ------------------------------------------------------------------------------


def _machine_dir(tmp: Path, doc: Any) -> Path:
    d = tmp / "machines"
    d.mkdir(exist_ok=True)
    doc = dict(doc)
    if doc["name"] == "cat-320":  # a second model of its own name, unless the case renames it
        doc["name"] = "cat-test"
    (d / "cat-test.yaml").write_text(dump(doc))
    return d


def _machine_argv(tmp: Path, d: Path) -> list[str]:
    return [*plan_argv(TASKS["tiny"], tmp), "--machine", "cat-test", "--machines", str(d)]


def _machine_number_case(path: tuple[Any, ...], label: str) -> None:
    def build(tmp: Path) -> tuple[list[str], list[str]]:
        d = _machine_dir(tmp, set_at(_load(MACHINE), path, BAD_NUMBERS[label]))
        return _machine_argv(tmp, d), ["cat-test.yaml", field_name(path)]

    case(f"machine-{'.'.join(map(str, path))}={label}")(build)


for _path in figure_paths(_load(MACHINE)):
    for _label in ("nan", "400 digits", "1e300", "-1e300", "string"):
        _machine_number_case(_path, _label)


def _machine_value_case(cid: str, path: tuple[Any, ...], value: Any, expect: list[str]) -> None:
    def build(tmp: Path) -> tuple[list[str], list[str]]:
        d = _machine_dir(tmp, set_at(_load(MACHINE), path, value))
        return _machine_argv(tmp, d), ["cat-test.yaml", *expect]

    case(f"machine-{cid}")(build)


_machine_value_case("boom-1e6", ("arm", "boom_m"), 1.0e6, ["boom_m", "30"])
_machine_value_case(
    "boom-range-5000", ("joints", "boom", "range_deg"), [-5000, 5000], ["range_deg"]
)
_machine_value_case("swing-two-turns", ("joints", "swing", "range_deg"), [-360, 360], ["range_deg"])
_machine_value_case("stick-1mm", ("arm", "stick_m"), 0.001, ["r_max_m"])
_machine_value_case("band-inverted", ("band", "r_min_m"), 50.0, ["r_min_m"])
_machine_value_case("name-bad", ("name",), "cat 320!", ["name"])


@case("machine-duplicate-name")
def _duplicate(tmp: Path) -> tuple[list[str], list[str]]:
    d = tmp / "machines"
    d.mkdir()
    shutil.copy(MACHINE, d / "a.yaml")
    return [*plan_argv(TASKS["tiny"], tmp), "--machines", str(d)], ["a.yaml", "already defined"]


@case("machine-dir-missing")
def _machine_dir_missing(tmp: Path) -> tuple[list[str], list[str]]:
    return [*plan_argv(TASKS["tiny"], tmp), "--machines", str(tmp / "none")], ["none", "--machines"]


@case("machine-latin-1")
def _machine_latin1(tmp: Path) -> tuple[list[str], list[str]]:
    d = tmp / "machines"
    d.mkdir()
    (d / "m.yaml").write_bytes(MACHINE.read_text().replace("Cat 320", "Cät 320").encode("latin-1"))
    return [*plan_argv(TASKS["tiny"], tmp), "--machines", str(d)], ["m.yaml", "UTF-8"]


# -- site files ---------------------------------------------------------------------------------


def _site_dir(tmp: Path) -> Path:
    d = tmp / "site"
    d.mkdir(exist_ok=True)
    for p in EXAMPLES.glob("*.yaml"):
        shutil.copy(p, d / p.name)
    return d


def _site_argv(tmp: Path, site: Path) -> list[str]:
    out = _out(tmp)
    return ["fleet", "simulate", str(site), "--hours", "0.01", "--out", str(out)]


def _site_number_case(path: tuple[Any, ...], label: str) -> None:
    def build(tmp: Path) -> tuple[list[str], list[str]]:
        site = _site_dir(tmp) / "site_default.yaml"
        site.write_text(dump(set_at(_load(SITE), path, BAD_NUMBERS[label])))
        return _site_argv(tmp, site), ["site_default.yaml", field_name(path)]

    case(f"site-{'.'.join(map(str, path))}={label}")(build)


for _path in figure_paths(_load(SITE)):
    for _label in ("nan", "1e300", "string"):
        _site_number_case(_path, _label)


def _site_key_case(path: tuple[Any, ...]) -> None:
    def build(tmp: Path) -> tuple[list[str], list[str]]:
        site = _site_dir(tmp) / "site_default.yaml"
        site.write_text(dump(rename_at(_load(SITE), path)))
        return _site_argv(tmp, site), ["site_default.yaml", str(path[-1])]

    case(f"site-rename-{'.'.join(map(str, path))}")(build)


for _path in list(keys(_load(SITE)))[:25]:
    _site_key_case(_path)


# -- tree files ---------------------------------------------------------------------------------


def _tree_case(
    cid: str, text: str | bytes, expect: list[str] | None = None, *, where_used: bool = False
) -> None:
    """``where_used``: the error may name the included file where the bad value lands."""

    def build(tmp: Path) -> tuple[list[str], list[str]]:
        tree = tmp / "tree.xml"
        shutil.copy(TREE.with_name("common.xml"), tmp / "common.xml")  # its include
        if isinstance(text, bytes):
            tree.write_bytes(text)
        else:
            tree.write_text(text, encoding="utf-8")
        out = _out(tmp)
        argv = ["trees", "show", str(tree), "--png", str(out / "plan.png")]
        return argv, [str(tmp) if where_used else str(tree), *(expect or [])]

    case(f"tree-{cid}")(build)


_XML = TREE.read_text(encoding="utf-8")
_tree_case("truncated", _XML[: len(_XML) // 2])
_tree_case("random-bytes", random.Random(7).randbytes(2048))
_tree_case("latin-1", _XML.replace("<root", "<!-- é --><root", 1).encode("latin-1"))
_tree_case(
    "unknown-node",
    _XML.replace('<SubTree ID="GuardedMission"', '<SubTree ID="GuardedMision"', 1),
    ["GuardedMision"],
)
_tree_case(
    "bad-port",
    _XML.replace('max_cycles="60"', 'max_cycles="-nan"', 1),
    ["max_cycles", "-nan"],
    where_used=True,
)
_tree_case("no-root", "<nothing/>")
_tree_case("empty", "")
_tree_case(
    "entity-bomb",
    '<?xml version="1.0"?><!DOCTYPE r [<!ENTITY a "aaaaaaaaaa"><!ENTITY b "&a;&a;&a;&a;&a;">'
    '<!ENTITY c "&b;&b;&b;&b;&b;">]><root BTCPP_format="4">&c;</root>',
)
_tree_case(
    "external-entity", '<!DOCTYPE r [<!ENTITY x SYSTEM "file:///etc/passwd">]><root>&x;</root>'
)
_tree_case("deep", "<root>" + "<Sequence>" * 3000 + "</Sequence>" * 3000 + "</root>")
_tree_case("huge", "<root>" + " " * 4_100_000 + "</root>", ["limited"])


# values passed into the library's GuardedMission subtree: the error names where the value lands
# (the port in common.xml) and says the enclosing <SubTree> set it
_SUBTREE_PORTS = (
    "replans",
    "move_timeout_msec",
    "max_cycles",
    "dig_retries",
    "dig_timeout_msec",
    "max_pauses",
    "max_pause_msec",
)
for _port in [p for p in _SUBTREE_PORTS if f'{p}="' in _XML]:  # those the library tree passes
    for _label, _bad in (
        ("nan", "nan"),
        ("word", "abc"),
        ("1e400", "1e400"),
        ("negative", "-5"),
        ("empty", ""),
    ):
        _old = f'{_port}="'
        _i = _XML.index(_old) + len(_old)
        _tree_case(
            f"port-{_port}={_label}",
            _XML[:_i] + _bad + _XML[_XML.index('"', _i) :],
            where_used=True,
        )


@case("tree-dev-zero")
def _tree_dev_zero(tmp: Path) -> tuple[list[str], list[str]]:
    return ["trees", "validate", "/dev/zero"], ["/dev/zero"]


@case("tree-route-point-not-in-plan")
def _tree_rp(tmp: Path) -> tuple[list[str], list[str]]:
    tree = tmp / "t.xml"
    tree.write_text(
        '<root BTCPP_format="4"><BehaviorTree ID="T"><Sequence>'
        '<BaseMove route_point="7"/></Sequence></BehaviorTree></root>'
    )
    out = _out(tmp)
    argv = ["run", str(TASKS["tiny"]), "--tree", str(tree), "--out", str(out / "run")]
    return argv, ["t.xml", "route_point", "0 to 1"]


# -- command-line arguments -----------------------------------------------------------------------


def _arg_case(cid: str, extra: list[str], expect: list[str], command: str = "run") -> None:
    def build(tmp: Path) -> tuple[list[str], list[str]]:
        out = _out(tmp)
        if command == "run":
            argv = ["run", str(TASKS["tiny"]), "--out", str(out / "run"), *extra]
        elif command == "plan":
            argv = [*plan_argv(TASKS["tiny"], tmp), *extra]
        else:
            argv = [*command.split(), *extra]
        argv = [a.replace("{out}", str(out)).replace("{tmp}", str(tmp)) for a in argv]
        return argv, expect

    case(f"arg-{command.split()[0]}-{cid}")(build)


for _v in ("-1", "4294967296", "abc", "1e3", str(10**40)):
    _arg_case(f"seed={_v}", ["--seed", _v], ["--seed"])
for _v in ("0", "nan", "-0.1", "0.0005", "inf", "x"):
    _arg_case(f"resolution={_v}", ["--resolution", _v], ["--resolution"])
for _v in ("-5", "0", "nan", "inf", "1e12"):
    _arg_case(f"max-sim-s={_v}", ["--max-sim-s", _v], ["--max-sim-s"])
for _v in ("-1", "0", "nan", "1e9"):
    _arg_case(f"hard-layer={_v}", ["--hard-layer", _v], ["--hard-layer"])


@case("arg-run-resolution-grid-too-big")
def _grid(tmp: Path) -> tuple[list[str], list[str]]:
    task = tmp / "long.yaml"
    task.write_text(TASKS["trench"].read_text().replace("length_m: 10.0", "length_m: 400.0"))
    argv = ["run", str(task), "--resolution", "0.02", "--out", str(_out(tmp) / "run")]
    return argv, ["--resolution", "at least"]


_arg_case("machine-unknown", ["--machine", "cat-999"], ["--machine", "cat-320"])
_arg_case("backend", ["--backend", "rrt"], ["--backend"])
_arg_case("tree-missing", ["--tree", "{tmp}/none.xml"], ["none.xml"])
_arg_case("mavlink-url", ["--mavlink", "serial:/dev/ttyS0"], ["--mavlink"])
_arg_case(
    "mavlink-key-missing",
    ["--mavlink", "udpout:127.0.0.1:9", "--mavlink-key-file", "{tmp}/k"],
    ["k"],
)
_arg_case(
    "mavlink-origin", ["--mavlink", "udpout:127.0.0.1:9", "--mavlink-origin", "north"], ["origin"]
)
_arg_case("out-is-a-file", ["--out", "{out}/plan.json"], ["plan.json", "--out"])
_arg_case("out-not-empty", ["--out", "{out}"], ["--out", "not empty"])
_arg_case("out-under-a-file", ["--out", "{out}/plan.json/run"], ["--out"])
_arg_case("out-read-only-fs", ["--out", "/proc/digsite-run"], ["/proc", "--out"])
_arg_case("o-read-only-fs", ["-o", "/proc/plan.json"], ["/proc", "--output"], command="plan")
_arg_case("resume-missing", ["--resume", "{tmp}/nothing"], ["nothing"], command="run")
_arg_case("no-task", [], ["TASK.yaml"], command="run --out {out}/run")
_arg_case("resume-a-file", ["--resume", "{out}/plan.json"], ["plan.json"], command="run")
_arg_case("resume-no-journal", ["--resume", "{out}"], ["journal"], command="run")
_arg_case("o-is-a-directory", ["-o", "{out}"], ["--output", "directory"], command="plan")
_arg_case("plot-no-suffix", ["--plot", "{out}/BAD"], ["--plot", ".png"], command="plan")
_arg_case("plot-jpeg", ["--plot", "{out}/x.jpg"], ["--plot"], command="plan")
_arg_case("tree-xml-dir", ["--tree-xml", "{out}"], ["--tree-xml"], command="plan")
_arg_case("o-same-as-plot", ["-o", "{out}/plan.png"], ["plan.png", "also given"], command="plan")
_arg_case("o-under-a-file", ["-o", "{out}/plan.json/x.json"], ["--output"], command="plan")
_arg_case("hours-neg", ["--hours", "-1"], ["--hours"], command=f"fleet simulate {SITE}")
_arg_case("hours-nan", ["--hours", "nan"], ["--hours"], command=f"fleet simulate {SITE}")
_arg_case("trucks-0", ["--trucks", "0"], ["--trucks"], command=f"fleet simulate {SITE}")
_arg_case("fleet-seed", ["--seed", "-3"], ["--seed"], command=f"fleet simulate {SITE}")
_arg_case("policy", ["--policy", "fastest"], ["fastest"], command=f"fleet simulate {SITE}")
_arg_case(
    "rtf", ["--real-time-factor", "0"], ["--real-time-factor"], command=f"fleet simulate {SITE}"
)
_arg_case(
    "fleet-out-file", ["--out", "{out}/plan.json"], ["--out"], command=f"fleet simulate {SITE}"
)
_arg_case("sweep-range", ["--trucks", "16..2"], ["--trucks"], command=f"fleet sweep {SITE}")
_arg_case("sweep-junk", ["--trucks", "a..b"], ["--trucks"], command=f"fleet sweep {SITE}")
_arg_case("replay-missing", ["{tmp}/none.mcap"], ["none.mcap"], command="replay")
_arg_case("show-png-dir", [str(TREE), "--png", "{out}"], ["--png"], command="trees show")
_arg_case("nodes-model-dir", ["-o", "{out}"], ["--output"], command="trees nodes-model")


@case("replay-random-bytes")
def _replay_junk(tmp: Path) -> tuple[list[str], list[str]]:
    f = tmp / "junk.mcap"
    f.write_bytes(random.Random(3).randbytes(5000))
    _out(tmp)
    return ["replay", str(f), "--report", str(tmp / "out" / "r")], ["junk.mcap"]


# -- the campaign -------------------------------------------------------------------------------


@pytest.mark.parametrize("c", CASES, ids=[c.id for c in CASES])
def test_bad_input(c: Case, tmp_path: Path) -> None:
    argv, expect = c.build(tmp_path)
    outcome = run_cli(argv, tmp_path / "out")
    assert not outcome.problems(expect=[e for e in expect if e]), (
        argv,
        outcome.problems(expect=expect),
    )


def test_campaign_is_big_enough() -> None:
    assert len(CASES) >= 200, len(CASES)
    assert len({c.id for c in CASES}) == len(CASES)


# -- random mutations of the example files (hypothesis) -------------------------------------


def _mutations() -> st.SearchStrategy[tuple[Any, ...]]:
    data = _load(TASKS["tiny"])
    paths = figure_paths(data)
    return st.tuples(st.sampled_from(paths), st.sampled_from(sorted(BAD_NUMBERS)))


@settings(
    max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(st.lists(_mutations(), min_size=1, max_size=4, unique_by=lambda m: m[0]))
def test_random_mutations_of_a_task(tmp_path: Path, mutations: list[tuple[Any, ...]]) -> None:
    doc = _load(TASKS["tiny"])
    for path, label in mutations:
        doc = set_at(doc, path, BAD_NUMBERS[label])
    task = tmp_path / "task.yaml"
    task.write_text(dump(doc))
    shutil.rmtree(tmp_path / "out", ignore_errors=True)
    outcome = run_cli(plan_argv(task, tmp_path), tmp_path / "out")
    assert not outcome.problems(expect=[str(task)])


@settings(
    max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(st.binary(min_size=1, max_size=300), st.integers(0, 2000))
def test_random_bytes_spliced_into_a_task(tmp_path: Path, junk: bytes, at: int) -> None:
    """Bytes spliced into a valid file: a clear error or a valid plan, never anything else."""
    raw = TASKS["tiny"].read_bytes()
    task = tmp_path / "task.yaml"
    task.write_bytes(raw[:at] + junk + raw[at:])
    shutil.rmtree(tmp_path / "out", ignore_errors=True)
    outcome = run_cli(["plan", str(task), "--json"], tmp_path / "out")
    assert not outcome.hung and outcome.traceback is None, outcome.traceback
    assert outcome.code in (0, 2) and "Traceback" not in outcome.stderr
    if outcome.code == 2:
        assert str(task) in outcome.stderr


# -- the real exit path -----------------------------------------------------------------------


@pytest.mark.parametrize(
    "cid", ["task-text-latin-1", "arg-run-seed=-1", "tree-dev-zero", "task-text-5.6-MB"]
)
def test_real_exit_path(cid: str, tmp_path: Path) -> None:
    """A few cases as a user runs them: a process, its exit status and its stderr."""
    (c,) = [c for c in CASES if c.id == cid]
    argv, expect = c.build(tmp_path)
    res = subprocess.run(
        [sys.executable, "-m", "app.cli", *argv],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=ROOT,
    )
    assert res.returncode == 2, res.stderr
    assert "Traceback" not in res.stderr
    assert all(e in res.stderr for e in expect if e), res.stderr
