"""Machine models: frozen ``MachineModel`` records loaded and validated from YAML files.

Bundled models live in ``skills/machines/*.yaml``; users add their own by dropping YAML files in
a directory given by ``--machines DIR`` or the ``DIGSITE_MACHINES`` environment variable
(``os.pathsep``-separated). Every figure is either a plain number or a mapping
``{value: ..., source: "...", estimate: "why this is an estimate"}`` so that the public source of
each figure stands beside it.
"""

from __future__ import annotations

import difflib
import math
import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from base.errors import MachineModelError, RegistryError
from base.registry import Registry
from base.validation import Fields, read_yaml
from skills.kinematics import reach_interval
from skills.machine_model import JOINTS, JointLimits, MachineModel

__all__ = [
    "BUNDLED_DIR",
    "JOINTS",
    "MACHINE_DIRS",
    "JointLimits",
    "MachineModel",
    "get_machine",
    "load_catalogue",
    "load_machine",
    "machine_dirs",
]

BUNDLED_DIR = Path(__file__).with_name("machines")
# Sane dimensions, checked before the kinematics allocates anything (its reach scan takes one
# sample per 0.1 m of arm): from a 1 t mini excavator to the largest mining shovels, with room.
MAX_LINK_M = 30.0
MAX_MASS_T = 2000.0
MAX_RADIUS_M = 60.0
MAX_SPEED_M_S = 10.0
MAX_RATE_DEG_S = 360.0
MAX_ACCEL_DEG_S2 = 3600.0
MAX_FILES_PER_DIR = 1000


# -- loading ------------------------------------------------------------------------------------


class _Figures:
    """Reads figures that may carry ``{value, source, estimate}`` and collects their sources."""

    def __init__(self) -> None:
        self.sources: dict[str, str] = {}
        self.estimates: dict[str, str] = {}

    def unwrap(self, f: Fields, key: str, default: Any = ...) -> Any:
        if not f.has(key) and default is not ...:
            return default
        value = f.raw(key)
        if isinstance(value, dict):
            sub = f.child(key)
            out = sub.raw("value")
            src = sub.string("source", "")
            est = sub.string("estimate", "")
            sub.done()
            if src:
                self.sources[f.path(key)] = src
            if est:
                self.estimates[f.path(key)] = est
            f.data[key] = out  # let the typed readers check the bare value
        return f.data[key]

    def number(self, f: Fields, key: str, default: Any = ..., **kw: Any) -> float:
        self.unwrap(f, key, default)
        return f.number(key, **kw) if f.has(key) or default is ... else float(default)

    def vector(
        self, f: Fields, key: str, n: int, default: Any = ..., **kw: Any
    ) -> tuple[float, ...]:
        self.unwrap(f, key, default)
        return f.vector(key, n, **kw) if f.has(key) or default is ... else tuple(default)


def _joint(fig: _Figures, f: Fields, name: str) -> JointLimits:
    j = f.child(name)
    lo, hi = fig.vector(j, "range_deg", 2, unit="deg", lo=-360.0, hi=360.0)
    if hi - lo > 360.0:
        raise j.fail(
            "range_deg",
            f"spans {hi - lo:g} deg, more than one turn",
            valid="[lo_deg, hi_deg] within -360..360 with hi - lo <= 360",
        )
    if not lo < hi:
        raise j.fail(
            "range_deg",
            f"lower bound {lo} must be below upper bound {hi}",
            valid="[lo_deg, hi_deg] with lo < hi",
        )
    rate = fig.number(j, "rate_deg_s", positive=True, hi=MAX_RATE_DEG_S, unit="deg/s")
    accel = fig.number(j, "accel_deg_s2", positive=True, hi=MAX_ACCEL_DEG_S2, unit="deg/s^2")
    j.done()
    return JointLimits(math.radians(lo), math.radians(hi), math.radians(rate), math.radians(accel))


def load_machine(path: str | Path) -> MachineModel:
    """Load and validate one machine model file."""
    path = Path(path)
    f = Fields(read_yaml(path, MachineModelError), file=path, error=MachineModelError)
    fig = _Figures()
    name = f.string("name")
    if not name or not all(c.isalnum() or c in "-_." for c in name):
        raise f.fail(
            "name",
            f"'{name}' is not a valid machine name",
            valid="letters, digits, '-', '_' or '.'",
        )
    display = f.string("display_name", name)
    mass = fig.number(f, "mass_t", positive=True, hi=MAX_MASS_T, unit="t")
    arm = f.child("arm")
    links = {
        k: fig.number(arm, k, positive=True, hi=MAX_LINK_M, unit="m")
        for k in ("boom_m", "stick_m", "bucket_m")
    }
    foot_x = fig.number(arm, "boom_foot_x_m", non_negative=True, hi=10.0, unit="m")
    foot_z = fig.number(arm, "boom_foot_z_m", positive=True, hi=15.0, unit="m")
    arm.done()
    jf = f.child("joints")
    joints = {n: _joint(fig, jf, n) for n in JOINTS}
    jf.done()
    bucket = f.child("bucket")
    heaped = fig.number(bucket, "heaped_m3", positive=True, hi=100.0, unit="m^3")
    width = fig.number(bucket, "width_m", positive=True, hi=10.0, unit="m")
    bucket.done()
    band = f.child("band")
    r_min = fig.number(band, "r_min_m", positive=True, hi=MAX_RADIUS_M, unit="m")
    r_max = fig.number(band, "r_max_m", positive=True, hi=MAX_RADIUS_M, unit="m")
    r_o = fig.number(band, "r_o_m", positive=True, hi=MAX_RADIUS_M, unit="m")
    dig_depth = fig.number(band, "typical_dig_depth_m", non_negative=True, hi=50.0, unit="m")
    max_depth = fig.number(band, "max_dig_depth_m", positive=True, hi=50.0, unit="m")
    band.done()
    uc = f.child("undercarriage")
    track_len = fig.number(uc, "track_length_m", positive=True, hi=30.0, unit="m")
    gauge = fig.number(uc, "track_gauge_m", positive=True, hi=20.0, unit="m")
    shoe = fig.number(uc, "shoe_width_m", positive=True, hi=5.0, unit="m")
    turn_r = fig.number(uc, "min_turning_radius_soft_m", positive=True, hi=100.0, unit="m")
    tail = fig.number(uc, "tail_swing_radius_m", positive=True, hi=MAX_RADIUS_M, unit="m")
    uc.done()
    perf = f.child("performance")
    travel = fig.number(perf, "travel_speed_m_s", positive=True, hi=MAX_SPEED_M_S, unit="m/s")
    turn_rate = fig.number(perf, "turn_rate_deg_s", positive=True, hi=MAX_RATE_DEG_S, unit="deg/s")
    perf.done()
    lidar = fig.vector(f, "lidar_mount_m", 3, (1.0, 1.2, 3.2), unit="m", lo=-20.0, hi=20.0)
    f.done()
    model = MachineModel(
        name=name,
        display_name=display,
        mass_t=mass,
        boom_m=links["boom_m"],
        stick_m=links["stick_m"],
        bucket_m=links["bucket_m"],
        boom_foot_x_m=foot_x,
        boom_foot_z_m=foot_z,
        joints=joints,
        bucket_heaped_m3=heaped,
        bucket_width_m=width,
        r_min_m=r_min,
        r_max_m=r_max,
        r_o_m=r_o,
        typical_dig_depth_m=dig_depth,
        max_dig_depth_m=max_depth,
        track_length_m=track_len,
        track_gauge_m=gauge,
        shoe_width_m=shoe,
        tail_swing_radius_m=tail,
        travel_speed_m_s=travel,
        turn_rate_rad_s=math.radians(turn_rate),
        min_turning_radius_soft_m=turn_r,
        lidar_mount_m=(lidar[0], lidar[1], lidar[2]),
        source_file=str(path),
        sources=fig.sources,
        estimates=fig.estimates,
    )
    validate_machine(model, f)
    return model


def validate_machine(model: MachineModel, f: Fields) -> None:
    """Check the digging band against the kinematics; name the figure that is wrong."""

    band = f.child("band")
    if not model.r_min_m < model.r_max_m:
        raise band.fail("r_min_m", f"r_min_m {model.r_min_m} must be below r_max_m {model.r_max_m}")
    if model.d_m <= 0:
        raise band.fail(
            "r_o_m",
            f"r_max - r_min - r_o = {model.d_m:.3f} m leaves no room to "
            "advance between route points",
            valid=f"r_o_m < {model.r_max_m - model.r_min_m:.3f}",
        )
    if model.typical_dig_depth_m >= model.max_dig_depth_m:
        raise band.fail("typical_dig_depth_m", "must be below max_dig_depth_m")
    for depth, label in (
        (0.0, "the ground plane"),
        (model.typical_dig_depth_m, "typical dig depth"),
    ):
        lo, hi = reach_interval(model, -depth)
        if model.r_max_m > hi + 1e-9:
            raise band.fail(
                "r_max_m",
                f"{model.r_max_m} m is beyond the arm's reach at {label} "
                f"({hi:.2f} m with these links and joint ranges)",
                valid=f"r_max_m <= {hi:.2f}, or check arm.* and joints.*",
            )
        if model.r_min_m < lo - 1e-9:
            raise band.fail(
                "r_min_m",
                f"{model.r_min_m} m is closer than the arm reaches at "
                f"{label} ({lo:.2f} m with these links and joint ranges)",
                valid=f"r_min_m >= {lo:.2f}, or check arm.* and joints.*",
            )


def _check_dir(name: str, path: Path) -> None:
    if not isinstance(path, Path):
        raise RegistryError(f"machine directory '{name}' is a {type(path).__name__}, not a Path")


# Packages that ship machine models register their directory (entry-point group digsite.machines)
MACHINE_DIRS: Registry[Path] = Registry("machine directory", "digsite.machines", check=_check_dir)


def machine_dirs(extra: Iterable[str | Path] = ()) -> list[Path]:
    """Directories searched for models: bundled, then those plugins register (by name), then
    ``DIGSITE_MACHINES``, then ``extra``."""
    dirs = [BUNDLED_DIR, *(path for _, path in MACHINE_DIRS.items())]
    env = os.environ.get("DIGSITE_MACHINES", "")
    dirs += [Path(p) for p in env.split(os.pathsep) if p]
    dirs += [Path(p) for p in extra]
    return dirs


def load_catalogue(extra_dirs: Iterable[str | Path] = ()) -> dict[str, MachineModel]:
    """Every model by name; two files defining the same name are refused, naming both."""
    out: dict[str, MachineModel] = {}
    seen: set[Path] = set()
    for d in machine_dirs(extra_dirs):
        if not d.is_dir():
            raise MachineModelError(
                "machine directory not found", file=d, field="--machines", valid="a directory"
            )
        paths = sorted(d.glob("*.yaml"))
        if len(paths) > MAX_FILES_PER_DIR:
            raise MachineModelError(
                f"holds {len(paths)} machine files",
                file=d,
                field="--machines",
                valid=f"at most {MAX_FILES_PER_DIR}",
            )
        for path in paths:
            if path.resolve() in seen:  # the same directory given twice
                continue
            seen.add(path.resolve())
            model = load_machine(path)
            if model.name in out:
                raise MachineModelError(
                    f"machine '{model.name}' is already defined in {out[model.name].source_file}",
                    file=path,
                    field="name",
                    line=_name_line(path),
                    valid="a name no other machine file uses (rename one of the two)",
                )
            out[model.name] = model
    return out


def _name_line(path: Path) -> int | None:
    data = read_yaml(path, MachineModelError)
    return getattr(data, "key_lines", {}).get("name")


def get_machine(
    name: str,
    extra_dirs: Iterable[str | Path] = (),
    *,
    file: str | Path | None = None,
    field: str = "machine",
    line: int | None = None,
) -> MachineModel:
    """Look a model up by name, with an error listing the known names."""
    catalogue = load_catalogue(extra_dirs)
    if name not in catalogue:
        close = difflib.get_close_matches(name, list(catalogue), n=1)
        hint = f"; did you mean '{close[0]}'?" if close else ""
        raise MachineModelError(
            f"unknown machine '{name}'{hint}",
            file=file,
            field=field,
            line=line,
            valid=", ".join(sorted(catalogue)),
        )
    return catalogue[name]
