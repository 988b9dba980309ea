"""The points of a sweep: grid axes (`NAME=V1,V2,…`) crossed, ranges (`NAME=LO:HI[:log]`) sampled.

A point is a mapping from each varied name to its value *as text*, as the user typed it for a grid
and as `repr(float)` for a sample, so the results table holds exactly what reproduces each run.
What a name means (which setting it changes) is the caller's business: the CLI maps names to
`mm-lab run` options, the live app to its settings.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass

import numpy as np

from app.errors import ConfigError

#: A sweep point: varied name -> value as text, in the order the axes were given.
Point = dict[str, str]
#: Most runs one sweep may have (docs/sweeps.md): a plan over it is refused before anything runs
#: (a typo such as --samples 1000000 would otherwise run for days and hold every row in memory).
MAX_RUNS = 100_000


@dataclass(frozen=True)
class GridAxis:
    """Every value of one option, crossed with the other grid axes."""

    name: str
    values: tuple[str, ...]


@dataclass(frozen=True)
class RangeAxis:
    """One option drawn uniformly (or log-uniformly) in [lo, hi], once per sample."""

    name: str
    lo: float
    hi: float
    log: bool = False
    integer: bool = False  #: draw whole numbers lo..hi (e.g. a seed)

    def value(self, u: float) -> str:
        """The value at quantile u in [0, 1) of the axis' distribution, as text."""
        if self.integer:
            return str(min(int(self.hi), math.floor(self.lo + u * (self.hi - self.lo + 1))))
        if self.log:
            return repr(float(math.exp(math.log(self.lo) + u * (math.log(self.hi) - math.log(self.lo)))))
        return repr(float(self.lo + u * (self.hi - self.lo)))


Axis = GridAxis | RangeAxis


def _number(text: str, what: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ConfigError(f"{what}: {text!r} is not a number") from None
    if not math.isfinite(value):
        raise ConfigError(f"{what}: {text!r} is not a finite number")
    return value


def parse_axis(spec: str) -> Axis:
    """`NAME=V1,V2,…` as a grid axis, `NAME=LO:HI` or `NAME=LO:HI:log` as a range."""
    name, eq, values = spec.partition("=")
    name = name.strip()
    if not eq or not name:
        raise ConfigError(f"--vary {spec!r}: expected NAME=V1,V2,... or NAME=LO:HI[:log]")
    if ":" in values and "," not in values:
        parts = [p.strip() for p in values.split(":")]
        if len(parts) not in (2, 3) or (len(parts) == 3 and parts[2] != "log"):
            raise ConfigError(f"--vary {spec!r}: a range is LO:HI or LO:HI:log")
        lo, hi = (_number(p, f"--vary {name}") for p in parts[:2])
        if not lo < hi:
            raise ConfigError(f"--vary {name}={values}: the range is empty (LO must be < HI)")
        if len(parts) == 3 and lo <= 0:
            raise ConfigError(f"--vary {name}={values}: a log range needs LO > 0")
        return RangeAxis(name, lo, hi, log=len(parts) == 3)
    grid = tuple(v.strip() for v in values.split(","))
    if not values.strip() or any(not v for v in grid):
        raise ConfigError(f"--vary {spec!r}: empty grid value (give NAME=V1,V2,...)")
    return GridAxis(name, grid)


def count_runs(axes: Sequence[Axis], samples: int | None = None) -> int:
    """How many points the axes make: the grid sizes multiplied, times the draws (nothing is built)."""
    return math.prod(len(a.values) for a in axes if isinstance(a, GridAxis)) * (samples or 1)


def check_plan(axes: Sequence[Axis], samples: int | None = None, limit: int = MAX_RUNS) -> int:
    """The number of runs of a valid plan; a ConfigError names what is wrong (too many runs included)."""
    names = [a.name for a in axes]
    duplicates = sorted({n for n in names if names.count(n) > 1})
    if duplicates:
        raise ConfigError(f"--vary {duplicates[0]} is given twice; give every value in one --vary")
    if not axes:
        raise ConfigError("nothing to sweep: give at least one --vary NAME=V1,V2,...")
    ranges = [a for a in axes if isinstance(a, RangeAxis)]
    if ranges and samples is None:
        raise ConfigError(f"--vary {ranges[0].name} samples a range: give --samples N")
    if samples is not None and not ranges:
        raise ConfigError("--samples needs a range to sample: --vary NAME=LO:HI[:log]")
    if samples is not None and samples < 1:
        raise ConfigError(f"--samples must be >= 1, got {samples}")
    runs = count_runs(axes, samples)
    if runs > limit:
        raise ConfigError(
            f"this sweep would be {runs:,} runs, more than the limit of {limit:,}; vary fewer values or split it"
        )
    return runs


def iter_points(axes: Sequence[Axis], samples: int | None = None, seed: int = 0) -> Iterator[Point]:
    """The points of `sweep_points`, one at a time (a plan is checked by `check_plan` first)."""
    names = [a.name for a in axes]
    grid = [a for a in axes if isinstance(a, GridAxis)]
    ranges = [a for a in axes if isinstance(a, RangeAxis)]
    u = np.random.default_rng(seed).random((int(samples or 0), len(ranges))) if ranges else np.empty((1, 0))
    for combo in itertools.product(*(a.values for a in grid)):
        fixed = dict(zip((a.name for a in grid), combo, strict=True))
        for row in u:
            merged = {**fixed, **{a.name: a.value(float(ui)) for a, ui in zip(ranges, row, strict=True)}}
            yield {n: merged[n] for n in names}


def sweep_points(axes: Sequence[Axis], samples: int | None = None, seed: int = 0, limit: int = MAX_RUNS) -> list[Point]:
    """The grid axes crossed (first axis slowest), each grid point with the same `samples` draws.

    Every grid point sees the same random draws (common random numbers), so a difference between
    grid points is never a difference of luck; the draws depend on `seed` only. A plan of more than
    `limit` points is refused before any is made.
    """
    check_plan(axes, samples, limit)
    return list(iter_points(axes, samples, seed))
