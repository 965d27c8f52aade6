"""The design of a sweep: which option sets it runs.

Three kinds of factor, combined as a product (every grid point with every case and every
random sample):

- ``[grid]``: each option with a list of values; every combination (last axis fastest);
- ``[[case]]``: listed option sets, for values that go together (a model and its
  parameters);
- ``[random]``: ``samples`` draws, seeded, of options given as ``{low, high}`` ranges
  (uniform, or log-uniform with ``log = true``; integers with ``integer = true``; a unit
  written on the bounds, ``low = "1mm"``) or ``{choices = [...]}``.
"""

import itertools
import math
import re
from dataclasses import dataclass

import numpy as np

from tissuesim.sweep.task import SpecError

_QUANTITY = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*([A-Za-z/0-9*]*)\s*$")


def _bound(name: str, value) -> tuple[float, str]:
    """A range bound as (number, unit); the unit is kept as written (converted by the
    command, like any option)."""
    if isinstance(value, bool) or not isinstance(value, int | float | str):
        raise SpecError(f"[random] {name}: a bound must be a number or a quantity like '4mm'")
    if not isinstance(value, str):
        return float(value), ""
    match = _QUANTITY.match(value)
    if match is None:
        raise SpecError(f"[random] {name}: cannot read {value!r} as a number with a unit")
    return float(match.group(1)), match.group(2)


@dataclass(frozen=True)
class Range:
    """A range an option is drawn from: uniform in [low, high], or in log when ``log``.

    Attributes:
        low, high: bounds in ``unit`` (as written in the spec).
        unit: written after the drawn number ("" for a plain number).
        integer: draw whole numbers (bounds included).
    """

    name: str
    low: float
    high: float
    unit: str = ""
    log: bool = False
    integer: bool = False

    def __post_init__(self) -> None:
        if not (math.isfinite(self.low) and math.isfinite(self.high) and self.low < self.high):
            raise SpecError(f"[random] {self.name}: needs finite low < high")
        if self.log and self.low <= 0:
            raise SpecError(f"[random] {self.name}: a log range needs low > 0")
        if self.integer and self.unit:
            raise SpecError(f"[random] {self.name}: an integer range takes plain numbers")

    def draw(self, rng: np.random.Generator):
        lo, hi = (math.log(self.low), math.log(self.high)) if self.log else (self.low, self.high)
        if self.integer and not self.log:
            return int(rng.integers(math.ceil(self.low), math.floor(self.high) + 1))
        v = rng.uniform(lo, hi)
        v = math.exp(v) if self.log else v
        if self.integer:
            return int(min(max(round(v), math.ceil(self.low)), math.floor(self.high)))
        return f"{v:.6g}{self.unit}" if self.unit else float(f"{v:.6g}")


@dataclass(frozen=True)
class Choice:
    """An option drawn uniformly from listed values."""

    name: str
    values: tuple

    def __post_init__(self) -> None:
        if not self.values:
            raise SpecError(f"[random] {self.name}: choices must not be empty")

    def draw(self, rng: np.random.Generator):
        return self.values[int(rng.integers(len(self.values)))]


def parse_random(table: dict) -> tuple[int, dict]:
    """``[random]`` -> (samples, option -> Range or Choice)."""
    table = dict(table)
    samples = table.pop("samples", None)
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        raise SpecError(f"[random] samples: give the number of draws, >= 1 (got {samples!r})")
    axes = {}
    for name, raw in table.items():
        if not isinstance(raw, dict):
            raise SpecError(f"[random] {name}: write {{low = .., high = ..}} or {{choices = [..]}}")
        unknown = set(raw) - {"low", "high", "log", "integer", "choices"}
        if unknown:
            raise SpecError(f"[random] {name}: unknown key {sorted(unknown)[0]!r}")
        if "choices" in raw:
            if set(raw) != {"choices"} or not isinstance(raw["choices"], list):
                raise SpecError(f"[random] {name}: choices = [...] stands alone")
            axes[name] = Choice(name, tuple(raw["choices"]))
            continue
        if "low" not in raw or "high" not in raw:
            raise SpecError(f"[random] {name}: needs low and high (or choices)")
        (lo, unit), (hi, unit_hi) = _bound(name, raw["low"]), _bound(name, raw["high"])
        if unit != unit_hi:
            raise SpecError(f"[random] {name}: low and high must have the same unit")
        flags = {k: raw.get(k, False) for k in ("log", "integer")}
        if not all(isinstance(v, bool) for v in flags.values()):
            raise SpecError(f"[random] {name}: log and integer are true or false")
        axes[name] = Range(name, lo, hi, unit, **flags)
    if not axes:
        raise SpecError("[random]: name at least one option to draw")
    return samples, axes


@dataclass(frozen=True)
class Design:
    """Grid axes, cases and random draws; :meth:`points` lists the option sets."""

    grid: tuple[tuple[str, tuple], ...] = ()
    cases: tuple[dict, ...] = ()
    samples: int = 0
    random: tuple[tuple[str, Range | Choice], ...] = ()
    seed: int = 0

    @staticmethod
    def from_spec(spec: dict, seed: int) -> "Design":
        grid = []
        for name, values in spec.get("grid", {}).items():
            if not isinstance(values, list) or not values:
                raise SpecError(f"[grid] {name}: give a non-empty list of values")
            grid.append((name, tuple(values)))
        cases = spec.get("case", [])
        if not isinstance(cases, list) or not all(isinstance(c, dict) and c for c in cases):
            raise SpecError("[[case]]: each case is a table of options")
        samples, random = (0, {})
        if "random" in spec:
            samples, random = parse_random(spec["random"])
        seen: set[str] = set()
        for factor in ({n for n, _ in grid}, set(random), set().union(*cases)):
            if seen & factor:
                raise SpecError(f"option {sorted(seen & factor)[0]!r} is set by two factors")
            seen |= factor
        return Design(tuple(grid), tuple(cases), samples, tuple(random.items()), seed)

    @property
    def swept(self) -> tuple[str, ...]:
        """Options the design varies, in the order the spec names them."""
        names = [n for n, _ in self.grid] + [n for c in self.cases for n in c]
        return tuple(dict.fromkeys(names + [n for n, _ in self.random]))

    def points(self) -> list[dict]:
        """Every option set, in a stable order (grid, then cases, then draws)."""
        rng = np.random.default_rng(self.seed)  # PCG64: the same draws on every machine
        draws = [{n: axis.draw(rng) for n, axis in self.random} for _ in range(self.samples)]
        grid = [
            dict(zip([n for n, _ in self.grid], combo, strict=True))
            for combo in itertools.product(*[v for _, v in self.grid])
        ]
        out = []
        for g in grid:
            for case in self.cases or [{}]:
                for draw in draws or [{}]:
                    out.append({**g, **case, **draw})
        return out
