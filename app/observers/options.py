"""Command-line flags for the observers: ``--record`` and ``--mavlink`` with its options, shared
by ``digsite run`` and ``digsite fleet simulate``."""

from __future__ import annotations

import argparse
import hashlib
import math
import re
from pathlib import Path
from typing import Any

from app.mavlink import check_url
from app.observers.groot import GrootObserver
from app.observers.recording import RecordingObserver
from app.observers.telemetry import DEFAULT_ORIGIN, MavlinkObserver, MavlinkOptions
from base.errors import InputError


def add_observer_options(p: argparse.ArgumentParser, *, origin: bool = True) -> None:
    """``--record``, ``--mavlink`` and the MAVLink options (``origin``: ``--mavlink-origin``,
    for commands without a site file)."""
    p.add_argument(
        "--record",
        metavar="FILE.mcap",
        help="record the run as MCAP with ROS 2 messages (Foxglove, rosbags)",
    )
    p.add_argument(
        "--mavlink",
        metavar="URL",
        help="MAVLink telemetry and ground-station commands, e.g. "
        "udpout:127.0.0.1:14550 (QGroundControl's port)",
    )
    p.add_argument(
        "--mavlink-gcs-sysid",
        type=int,
        default=255,
        metavar="N",
        help="system id of the only ground station obeyed (default 255)",
    )
    p.add_argument(
        "--mavlink-key-file",
        metavar="FILE",
        help="MAVLink 2 signing key: 64 hex digits, or a passphrase (SHA-256 of it, "
        "as MAVProxy's `signing setup`); then only signed commands are obeyed",
    )
    if origin:
        p.add_argument(
            "--mavlink-origin",
            metavar="LAT,LON[,ALT]",
            help="geodetic position of the map origin for GLOBAL_POSITION_INT "
            f"(default {DEFAULT_ORIGIN[0]},{DEFAULT_ORIGIN[1]},"
            f"{DEFAULT_ORIGIN[2]:g}, the default site's)",
        )


def mavlink_options(
    args: argparse.Namespace, origin: tuple[float, float, float] | None = None
) -> MavlinkOptions | None:
    """The MAVLink options from the flags (None without ``--mavlink``); ``origin`` (a site's)
    is used when the command has no ``--mavlink-origin``."""
    if not getattr(args, "mavlink", None):
        return None
    text = getattr(args, "mavlink_origin", None)
    where = parse_origin(text) if text else (origin or DEFAULT_ORIGIN)
    if not 1 <= args.mavlink_gcs_sysid <= 255:
        raise InputError(
            f"{args.mavlink_gcs_sysid} is not a MAVLink system id",
            field="--mavlink-gcs-sysid",
            valid="1 to 255",
        )

    check_url(args.mavlink)
    key = read_signing_key(args.mavlink_key_file) if args.mavlink_key_file else None
    return MavlinkOptions(args.mavlink, where, args.mavlink_gcs_sysid, key)


def parse_origin(text: str) -> tuple[float, float, float]:
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        values = []
    ok = len(values) in (2, 3) and all(math.isfinite(v) for v in values)
    if not ok or not (-90 <= values[0] <= 90 and -180 <= values[1] <= 180):
        raise InputError(
            f"{text!r} is not a geodetic position",
            field="--mavlink-origin",
            valid="LAT,LON or LAT,LON,ALT in degrees and metres, e.g. 47.3769,8.5417",
        )
    return values[0], values[1], values[2] if len(values) == 3 else 0.0


def read_signing_key(path: str | Path) -> bytes:
    """A 32-byte key from a file of 64 hex digits, else the SHA-256 of the file's passphrase."""
    p = Path(path)
    if not p.is_file():
        raise InputError(
            "no such key file",
            file=p,
            field="--mavlink-key-file",
            valid="a file holding 64 hex digits or a passphrase",
        )
    text = p.read_text(encoding="utf-8").strip()
    if not text:
        raise InputError(
            "the key file is empty",
            file=p,
            field="--mavlink-key-file",
            valid="64 hex digits or a passphrase",
        )
    if re.fullmatch(r"[0-9a-fA-F]{64}", text):
        return bytes.fromhex(text)
    return hashlib.sha256(text.encode("utf-8")).digest()


def run_observers(args: argparse.Namespace) -> list[Any]:
    """The observers ``digsite run`` passes to its session."""
    observers: list[Any] = []
    if getattr(args, "record", None):
        check_mcap(args.record)
        observers.append(RecordingObserver(args.record))
    options = mavlink_options(args)
    if options is not None:
        observers.append(MavlinkObserver(options))
    if getattr(args, "groot", None) is not None:
        observers.append(GrootObserver(args.groot, host=args.groot_host))
    return observers


def add_groot_options(p: argparse.ArgumentParser) -> None:
    """``--groot [PORT]`` and ``--groot-host``: serve the running tree to Groot2 clients."""
    p.add_argument(
        "--groot",
        nargs="?",
        type=int,
        const=1667,
        default=None,
        metavar="PORT",
        help="serve the running tree over ZeroMQ in Groot2's protocol (REP on PORT, default "
        "1667, PUB on PORT+1) for Groot2 or `btview snapshot --source groot2://HOST:PORT`",
    )
    p.add_argument(
        "--groot-host",
        default="127.0.0.1",
        metavar="HOST",
        help="address to serve Groot2 on (default 127.0.0.1; * for every interface)",
    )


def close_all(observers: list[Any]) -> None:
    """Close what the observers hold open (after an error the session did not finish)."""
    for obs in observers:
        close = getattr(obs, "close", None)
        if close is not None:
            close()


def check_mcap(path: str) -> None:
    if Path(path).suffix != ".mcap":
        raise InputError(
            "a recording must be an .mcap file",
            file=path,
            field="--record",
            valid="a path ending in .mcap",
        )
