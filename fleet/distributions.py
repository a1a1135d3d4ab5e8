"""Time distributions for the schedule fidelity: pass cycles, dump durations, haul-time factors.

A ``Distribution`` is a frozen record parsed once from the site file; ``sample`` takes a seeded
``numpy.random.Generator`` so every draw is reproducible. Samples are clipped to ``min_s`` (a pass
cannot take zero or negative time) and, if given, ``max_s``. ``fit`` estimates one from measured
samples (a schedule or passes CSV of an earlier run).
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum

import numpy as np

from base.validation import Fields


class DistKind(str, Enum):
    FIXED = "fixed"
    NORMAL = "normal"
    LOGNORMAL = "lognormal"
    EXPONENTIAL = "exponential"


@dataclass(frozen=True)
class Distribution:
    """A positive random quantity: ``mean`` and ``std`` in the quantity's unit (usually s).

    ``fixed`` ignores ``std``; ``exponential`` has std = mean - shift (``shift`` is its lower
    bound, e.g. a minimum pass time); ``lognormal`` is parametrised by its own mean and std.
    """

    kind: DistKind
    mean: float
    std: float = 0.0
    shift: float = 0.0
    min_value: float = 0.0
    max_value: float | None = None

    def sample(self, rng: np.random.Generator) -> float:
        """One draw, clipped to [min_value, max_value]."""
        return self._clip(self._raw(rng))

    def _raw(self, rng: np.random.Generator) -> float:
        spread = self.std > 0.0 or self.kind is DistKind.EXPONENTIAL
        if self.kind is DistKind.FIXED or not spread:
            return self.mean
        if self.kind is DistKind.NORMAL:
            return float(rng.normal(self.mean, self.std))
        if self.kind is DistKind.LOGNORMAL:
            sigma2 = math.log1p((self.std / self.mean) ** 2)
            mu = math.log(self.mean) - sigma2 / 2.0
            return float(rng.lognormal(mu, math.sqrt(sigma2)))
        return self.shift + float(rng.exponential(max(self.mean - self.shift, 0.0)))

    def _clip(self, x: float) -> float:
        x = max(x, self.min_value)
        return min(x, self.max_value) if self.max_value is not None else x

    def scaled(self, factor: float) -> Distribution:
        """The same shape with mean, std and shift multiplied by ``factor``."""
        hi = self.max_value * factor if self.max_value is not None else None
        return Distribution(
            self.kind,
            self.mean * factor,
            self.std * factor,
            self.shift * factor,
            self.min_value * factor,
            hi,
        )

    def describe(self) -> str:
        if self.kind is DistKind.FIXED:
            return f"fixed {self.mean:g}"
        if self.kind is DistKind.EXPONENTIAL:
            shift = f" shift {self.shift:g}" if self.shift else ""
            return f"exponential mean {self.mean:g}{shift}"
        return f"{self.kind.value} mean {self.mean:g} std {self.std:g}"


def fixed(value: float) -> Distribution:
    return Distribution(DistKind.FIXED, value, min_value=value)


def fit(kind: DistKind | str, samples: Sequence[float], *, min_value: float = 0.0) -> Distribution:
    """Moment fit of ``kind`` to samples (mean and sample std; exponential: shift = min)."""
    kind = DistKind(kind)
    x = np.asarray(samples, dtype=float)
    if x.size == 0:
        raise ValueError("no samples to fit")
    mean = float(x.mean())
    std = float(x.std(ddof=1)) if x.size > 1 else 0.0
    if kind is DistKind.FIXED:
        return Distribution(kind, mean, min_value=min_value)
    if kind is DistKind.EXPONENTIAL:
        return Distribution(kind, mean, mean - float(x.min()), float(x.min()), min_value)
    return Distribution(kind, mean, std, min_value=min_value)


def parse_distribution(f: Fields, *, unit: str = "s", min_value: float = 0.0) -> Distribution:
    """Read a mapping ``{distribution: KIND, mean_s: .., std_s: .., min_s: .., max_s: ..}``.

    Keys carry the unit suffix (``mean_s`` for seconds); an exponential takes ``mean_s`` and an
    optional ``shift_s``. ``f.done()`` is called, so unknown keys are rejected.
    """
    kinds = [k.value for k in DistKind]
    kind = DistKind(f.string("distribution", choices=kinds))
    u = f"_{unit}" if unit else ""
    mean = f.number(f"mean{u}", positive=True, unit=unit)
    std = 0.0
    shift = 0.0
    if kind in (DistKind.NORMAL, DistKind.LOGNORMAL):
        std = f.number(f"std{u}", non_negative=True, unit=unit)
    elif kind is DistKind.EXPONENTIAL:
        shift = f.number(f"shift{u}", 0.0, non_negative=True, unit=unit)
        if shift >= mean:
            raise f.fail(f"shift{u}", f"the shift {shift:g} must be below the mean {mean:g}")
    lo = f.number(f"min{u}", max(min_value, shift), non_negative=True, unit=unit)
    hi = f.number(f"max{u}", None, positive=True, unit=unit)
    if hi is not None and hi <= lo:
        raise f.fail(f"max{u}", f"max {hi:g} must be above min {lo:g}")
    f.done()
    return Distribution(kind, mean, std, shift, lo, hi)


def parse_number_or_distribution(
    f: Fields, key: str, default: float | None = None, *, unit: str = "s"
) -> Distribution:
    """``key: 60`` (fixed) or ``key: {distribution: normal, mean_s: 60, std_s: 8}``."""
    value = f.raw(key, default)
    if isinstance(value, dict):
        return parse_distribution(f.child(key), unit=unit)
    if default is None:
        return fixed(f.number(key, positive=True, unit=unit))
    return fixed(f.number(key, default, positive=True, unit=unit))


def rng_for(seed: int, *names: str) -> np.random.Generator:
    """An independent, reproducible stream per named component (``rng_for(7, "loader", "exc2")``).

    Keys come from CRC32 of the names, so adding a truck does not shift another truck's draws:
    fleet-size sweeps use common random numbers.
    """
    key = [zlib.crc32(n.encode("utf-8")) for n in names]
    return np.random.default_rng(np.random.SeedSequence(entropy=seed, spawn_key=key))
