"""``Recorder``: every run recorded as MCAP with ROS 2 CDR messages, for Foxglove and ROS 2 tools.

The file has profile ``ros2``, schemas in ``ros2msg`` (the Jazzy ``.msg`` texts embedded in
``app.ros_msgs``) and channels in ``cdr``; mcap-ros2-support serialises, so recording needs
neither rclpy nor a ROS installation. Topics are the ones the ROS 2 nodes use
(``app.ros.topics``), so a recording of a simulated run and a bag of a real one look alike:

    /<id>/points, joint_states, pose, bucket_load, joint_trajectory, cmd_vel, plan/path,
    plan/markers, tree/xml, tree/status, truck/bed
    /site/terrain (organised PointCloud2 height grid), /site/trucks/<truck>/pose, /site/kpis,
    /site/kpi/<name>

Log times are simulation seconds (``t``) from ``start_time_ns`` (default 0, the Unix epoch), and
message header stamps carry the same ``t``. See docs/recording.md.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from app.ros import conversions as cv
from app.ros.topics import (
    EXCAVATOR_TOPICS,
    SITE_TOPICS,
    TRUCK_POSE,
    kpi_topic,
    site_topic,
    truck_pose_topic,
)
from app.ros_msgs import schema_text
from base.errors import InputError, require
from base.geometry import Pose2D
from skills.machine_port import (
    BasePath,
    BasePose,
    JointState,
    JointTrajectory,
    Observation,
    TruckBed,
)

PROFILE = "ros2"


class Recorder:
    """Write an MCAP recording: ``with Recorder("run.mcap") as rec: rec.pose(t, "exc1", p)``."""

    def __init__(
        self,
        path: str | Path,
        *,
        start_time_ns: int = 0,
        chunk_size: int = 1024 * 1024,
        compress: bool = True,
        cloud_period_s: float = 0.0,
    ) -> None:
        writer_mod: Any = require("mcap_ros2.writer", "mcap")
        mcap_writer: Any = require("mcap.writer", "mcap")
        self.filename = Path(path)
        if self.filename.suffix != ".mcap":
            raise InputError(
                "a recording must be an .mcap file",
                file=self.filename,
                field="--record",
                valid="a path ending in .mcap",
            )
        self.filename.parent.mkdir(parents=True, exist_ok=True)
        self._file = self.filename.open("wb")
        compression = (
            mcap_writer.CompressionType.ZSTD if compress else mcap_writer.CompressionType.NONE
        )
        self._writer = writer_mod.Writer(self._file, chunk_size=chunk_size, compression=compression)
        self._schemas: dict[str, Any] = {}
        self.start_time_ns = start_time_ns
        self.counts: Counter[str] = Counter()
        # observation() keeps one scan per cloud_period_s per machine (0: every scan); a
        # 20 000-point scan is 240 kB, so full-rate LiDAR dominates a recording's size
        self.cloud_period_s = cloud_period_s
        self._cloud_stamps: dict[str, float] = {}
        self._closed = False

    # --- lifecycle -----------------------------------------------------------------------------

    def __enter__(self) -> Recorder:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def close(self) -> None:
        if not self._closed:
            self._writer.finish()
            self._file.close()
            self._closed = True

    @property
    def messages(self) -> int:
        return sum(self.counts.values())

    def metadata(self, name: str, data: Mapping[str, Any]) -> None:
        """An MCAP metadata record (e.g. ``"digsite"``: scenario, seed, machines)."""
        self._writer.add_metadata(name, {str(k): str(v) for k, v in data.items()})

    # --- generic -------------------------------------------------------------------------------

    def _schema(self, type_name: str) -> Any:
        schema = self._schemas.get(type_name)
        if schema is None:
            schema = self._writer.register_msgdef(type_name, schema_text(type_name))
            self._schemas[type_name] = schema
        return schema

    def _log_time(self, t_s: float) -> int:
        return self.start_time_ns + max(0, round(t_s * 1e9))

    def write(self, topic: str, type_name: str, t_s: float, message: Mapping[str, Any]) -> None:
        """Write one message (plain form from ``app.ros.conversions``) at sim time ``t_s``."""
        schema = self._schema(type_name)
        log_time = self._log_time(t_s)
        self._writer.write_message(
            topic,
            schema,
            message,
            log_time=log_time,
            publish_time=log_time,
            sequence=self.counts[topic],
        )
        self.counts[topic] += 1

    def write_cdr(self, topic: str, type_name: str, t_s: float, data: bytes) -> None:
        """Write a message already serialised as CDR (``conversions.trajectory_cdr``: the
        dictionary encoder takes about 60 ms for a 2000-sample trajectory, numpy 3 ms)."""
        schema = self._schema(type_name)
        raw, channels = self._writer._writer, self._writer._channel_ids  # mcap_ros2's own
        if topic not in channels:
            channels[topic] = raw.register_channel(
                topic=topic, message_encoding="cdr", schema_id=schema.id
            )
        log_time = self._log_time(t_s)
        raw.add_message(
            channel_id=channels[topic],
            log_time=log_time,
            publish_time=log_time,
            sequence=self.counts[topic],
            data=bytes(data),
        )
        self.counts[topic] += 1

    def _excavator(self, machine_id: str, rel: str, t_s: float, message: Mapping[str, Any]) -> None:
        self.write(f"/{machine_id}/{rel}", EXCAVATOR_TOPICS[rel][0], t_s, message)

    # --- an excavator's topics -----------------------------------------------------------------

    def point_cloud(self, t_s: float, machine_id: str, points_map: ArrayLike) -> None:
        self._excavator(machine_id, "points", t_s, cv.point_cloud_msg(points_map, t_s))

    def joint_states(self, t_s: float, machine_id: str, joints: JointState) -> None:
        self._excavator(machine_id, "joint_states", t_s, cv.joint_state_msg(joints))

    def pose(self, t_s: float, machine_id: str, pose: BasePose) -> None:
        self._excavator(machine_id, "pose", t_s, cv.pose_msg(pose))

    def bucket_load(self, t_s: float, machine_id: str, load_m3: float) -> None:
        self._excavator(machine_id, "bucket_load", t_s, cv.float_msg(load_m3))

    def joint_trajectory(self, t_s: float, machine_id: str, trajectory: JointTrajectory) -> None:
        """The trajectory (stamped ``t_s``, when it was started) and its phases/may_cut meta."""
        self._excavator(machine_id, "joint_trajectory/meta", t_s, cv.trajectory_meta(trajectory))
        self.write_cdr(
            f"/{machine_id}/joint_trajectory",
            EXCAVATOR_TOPICS["joint_trajectory"][0],
            t_s,
            cv.trajectory_cdr(trajectory, t_s),
        )

    def cmd_vel(self, t_s: float, machine_id: str, v_m_s: float, omega_rad_s: float) -> None:
        self._excavator(machine_id, "cmd_vel", t_s, cv.twist_msg(v_m_s, omega_rad_s))

    def path(self, t_s: float, machine_id: str, path: BasePath | None) -> None:
        """The base path started at ``t_s`` (``None``: the path ended)."""
        self._excavator(machine_id, "plan/path", t_s, cv.path_msg(path, t_s))

    def markers(self, t_s: float, machine_id: str, plan: Any) -> None:
        """An ``base.plan.Plan`` as markers (regions, route points, nominal path)."""
        self._excavator(machine_id, "plan/markers", t_s, cv.plan_markers_msg(plan, t_s))

    def tree_xml(self, t_s: float, machine_id: str, xml: str) -> None:
        self._excavator(machine_id, "tree/xml", t_s, cv.string_msg(xml))

    def tree_status(self, t_s: float, machine_id: str, status: Mapping[str, Any] | str) -> None:
        """Tree status JSON (``conversions.tree_status(root, t)`` gives the usual dict)."""
        self._excavator(machine_id, "tree/status", t_s, cv.json_msg(status))

    def truck_bed(self, t_s: float, machine_id: str, bed: TruckBed) -> None:
        self._excavator(machine_id, "truck/bed", t_s, cv.truck_bed_msg(bed, t_s))

    def truck_bed_gone(self, t_s: float, machine_id: str, truck_id: str) -> None:
        """The truck left: a DELETE marker for its bed (displays stop drawing it)."""
        self._excavator(machine_id, "truck/bed", t_s, cv.truck_bed_gone_msg(truck_id, t_s))

    def observation(self, machine_id: str, obs: Observation) -> None:
        """Joint states, pose and bucket load at ``obs.time_s``, and the scan when it is new
        (and at least ``cloud_period_s`` after the last one recorded)."""
        t = obs.time_s
        self.joint_states(t, machine_id, obs.joints)
        self.pose(t, machine_id, obs.base)
        self.bucket_load(t, machine_id, obs.bucket_load_m3)
        cloud = obs.cloud
        last = self._cloud_stamps.get(machine_id)
        if cloud is not None and (
            last is None
            or (cloud.stamp_s != last and cloud.stamp_s - last >= self.cloud_period_s - 1e-9)
        ):
            self._cloud_stamps[machine_id] = cloud.stamp_s
            self.point_cloud(cloud.stamp_s, machine_id, cloud.points_map)

    # --- the site ------------------------------------------------------------------------------

    def terrain_snapshot(
        self,
        t_s: float,
        heights_m: ArrayLike,
        origin_xy_m: tuple[float, float],
        resolution_m: float,
    ) -> None:
        """The terrain height grid as an organised PointCloud2 (row i = y, column j = x, at cell
        centres from ``origin_xy_m``, the grid's lower-left corner): Foxglove draws it in 3D,
        coloured by z, and ``conversions.grid_from_cloud`` gives the grid back."""
        h = np.asarray(heights_m, dtype=float)
        self.write(
            site_topic("terrain"),
            SITE_TOPICS["terrain"][0],
            t_s,
            cv.grid_cloud_msg(h, origin_xy_m, resolution_m, t_s),
        )

    def truck_pose(self, t_s: float, truck_id: str, pose: Pose2D, z_m: float = 0.0) -> None:
        self.write(
            truck_pose_topic(truck_id),
            TRUCK_POSE[0],
            t_s,
            cv.truck_pose_msg(truck_id, pose, t_s, z_m),
        )

    def kpis(self, t_s: float, kpis: Mapping[str, Any]) -> None:
        """Fleet KPIs: the whole dict as JSON on ``/site/kpis`` (tables, replay), and each
        numeric one as ``std_msgs/Float64`` on ``/site/kpi/<name>`` (Foxglove's Plot panel);
        a dict of numbers per machine becomes ``/site/kpi/<name>/<machine>``."""
        self.write(site_topic("kpis"), SITE_TOPICS["kpis"][0], t_s, cv.json_msg(kpis))
        for name, value in kpis.items():
            if _is_number(value):
                self.write(kpi_topic(name), "std_msgs/msg/Float64", t_s, cv.float_msg(value))
            elif isinstance(value, Mapping):
                for key, v in value.items():
                    if _is_number(v):
                        self.write(
                            kpi_topic(name, key), "std_msgs/msg/Float64", t_s, cv.float_msg(v)
                        )


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


# --- reading -----------------------------------------------------------------------------------


@dataclass(frozen=True)
class TopicSummary:
    topic: str
    type_name: str
    count: int


@dataclass(frozen=True)
class RecordingSummary:
    """What ``digsite replay`` prints: topics, counts and the time span (simulation seconds)."""

    path: Path
    profile: str
    topics: tuple[TopicSummary, ...]
    start_s: float
    end_s: float
    size_bytes: int
    metadata: dict[str, dict[str, str]]

    @property
    def duration_s(self) -> float:
        return self.end_s - self.start_s

    @property
    def messages(self) -> int:
        return sum(t.count for t in self.topics)


def _open_reader(path: Path, f: Any) -> Any:
    reader_mod: Any = require("mcap.reader", "mcap")
    decoder: Any = require("mcap_ros2.decoder", "mcap")
    try:
        reader = reader_mod.make_reader(f, decoder_factories=[decoder.DecoderFactory()])
        reader.get_header()
    except Exception as exc:  # the mcap library raises its own errors for non-MCAP bytes
        raise InputError(
            f"not a readable MCAP file ({exc})", file=path, valid="a recording written by --record"
        ) from exc
    return reader


def _check_file(path: str | Path) -> Path:
    p = Path(path)
    if not p.is_file():
        raise InputError("no such recording", file=p, valid="an existing .mcap file")
    return p


def read_summary(path: str | Path, *, start_time_ns: int = 0) -> RecordingSummary:
    """Topics, counts, time span and metadata of a recording, from its summary section (or a
    full scan when it has none, e.g. a file cut short by a crash)."""
    p = _check_file(path)
    with p.open("rb") as f:
        reader = _open_reader(p, f)
        profile = reader.get_header().profile
        summary = reader.get_summary()
        meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        if summary is not None and summary.statistics is not None:
            stats = summary.statistics
            topics = tuple(
                sorted(
                    (
                        TopicSummary(
                            ch.topic,
                            summary.schemas[ch.schema_id].name,
                            stats.channel_message_counts.get(cid, 0),
                        )
                        for cid, ch in summary.channels.items()
                    ),
                    key=lambda s: s.topic,
                )
            )
            span = (stats.message_start_time, stats.message_end_time)
        else:
            topics, span = _scan(reader)
    to_s = 1e-9
    return RecordingSummary(
        p,
        profile,
        topics,
        (span[0] - start_time_ns) * to_s,
        (span[1] - start_time_ns) * to_s,
        p.stat().st_size,
        meta,
    )


def _scan(reader: Any) -> tuple[tuple[TopicSummary, ...], tuple[int, int]]:
    counts: Counter[str] = Counter()
    types: dict[str, str] = {}
    lo, hi = None, None
    for schema, channel, message in reader.iter_messages():
        counts[channel.topic] += 1
        types[channel.topic] = schema.name if schema is not None else ""
        lo = message.log_time if lo is None else min(lo, message.log_time)
        hi = message.log_time if hi is None else max(hi, message.log_time)
    topics = tuple(TopicSummary(t, types[t], counts[t]) for t in sorted(counts))
    return topics, (lo or 0, hi or 0)


def read_messages(
    path: str | Path, topics: list[str] | None = None, *, start_time_ns: int = 0
) -> Iterator[tuple[str, float, Any]]:
    """(topic, sim time s, decoded message) for ``topics`` (all when None), in log-time order.
    Messages decode to objects with the ROS field names, which ``conversions`` reads."""
    p = _check_file(path)
    with p.open("rb") as f:
        reader = _open_reader(p, f)
        for _, channel, message, decoded in reader.iter_decoded_messages(
            topics=topics, log_time_order=True
        ):
            yield channel.topic, (message.log_time - start_time_ns) * 1e-9, decoded
