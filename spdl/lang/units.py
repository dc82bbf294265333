"""Units and dimensions: every quantity is converted to the model's own units.

A dimension is a vector of exponents over (time, distance, energy, mass). The
model picks one unit per base dimension (``unit time = min;``); a unit the
tables below do not know becomes a *custom* unit (``unit time = step;``) that
converts to nothing else.
"""

from __future__ import annotations

from dataclasses import dataclass

Dim = tuple[int, int, int, int]
BASE_DIMENSIONS = ("time", "distance", "energy", "mass")

TIME: Dim = (1, 0, 0, 0)
DISTANCE: Dim = (0, 1, 0, 0)
ENERGY: Dim = (0, 0, 1, 0)
MASS: Dim = (0, 0, 0, 1)
SPEED: Dim = (-1, 1, 0, 0)
POWER: Dim = (-1, 0, 1, 0)
ENERGY_PER_DISTANCE: Dim = (0, -1, 1, 0)
NONE: Dim = (0, 0, 0, 0)

#: unit → (dimension, size in SI units)
KNOWN_UNITS: dict[str, tuple[Dim, float]] = {
    "ms": (TIME, 1e-3),
    "s": (TIME, 1.0),
    "min": (TIME, 60.0),
    "h": (TIME, 3600.0),
    "mm": (DISTANCE, 1e-3),
    "cm": (DISTANCE, 1e-2),
    "m": (DISTANCE, 1.0),
    "km": (DISTANCE, 1e3),
    "J": (ENERGY, 1.0),
    "kJ": (ENERGY, 1e3),
    "MJ": (ENERGY, 1e6),
    "Wh": (ENERGY, 3600.0),
    "kWh": (ENERGY, 3.6e6),
    "W": (POWER, 1.0),
    "kW": (POWER, 1e3),
    "g": (MASS, 1e-3),
    "kg": (MASS, 1.0),
}

#: spellings people reach for → the unit spdl knows (used for "did you mean")
UNIT_ALIASES = {
    "sec": "s", "secs": "s", "second": "s", "seconds": "s", "mins": "min", "minute": "min", "minutes": "min",
    "hr": "h", "hrs": "h", "hour": "h", "hours": "h", "meter": "m", "meters": "m", "metre": "m", "metres": "m",
    "kilometer": "km", "joule": "J", "joules": "J", "j": "J", "kj": "kJ", "wh": "Wh", "kwh": "kWh", "w": "W",
    "kilogram": "kg", "kgs": "kg", "gram": "g",
}

DEFAULT_UNITS = {"time": "s", "distance": "m", "energy": "J", "mass": "kg"}


def dimension_name(dim: Dim | None) -> str:
    names = {
        None: "a plain number",
        NONE: "a plain number",
        TIME: "a time",
        DISTANCE: "a distance",
        ENERGY: "an energy",
        MASS: "a mass",
        SPEED: "a speed (distance/time)",
        POWER: "a power (energy/time)",
        ENERGY_PER_DISTANCE: "an energy per distance",
    }
    if dim in names:
        return names[dim]
    assert dim is not None  # (None, a plain number, is named above)
    parts = [f"{n}^{e}" for n, e in zip(BASE_DIMENSIONS, dim, strict=True) if e]
    return "a quantity of dimension " + "·".join(parts)


class UnitError(ValueError):
    """A unit that is unknown or cannot be converted; the message says why."""

    def __init__(self, message: str, help: str | None = None, unknown: bool = False):
        super().__init__(message)
        self.help = help
        self.unknown = unknown


@dataclass(frozen=True)
class UnitSystem:
    time: str = "s"
    distance: str = "m"
    energy: str = "J"
    mass: str = "kg"

    def base(self, dimension: str) -> str:
        return getattr(self, dimension)

    def is_custom(self, dimension: str) -> bool:
        unit = self.base(dimension)
        return unit not in KNOWN_UNITS or KNOWN_UNITS[unit][0] != _BASE_DIM[dimension]

    def known_names(self) -> list[str]:
        return sorted(set(KNOWN_UNITS) | {self.base(d) for d in BASE_DIMENSIONS})

    def convert(self, unit: str) -> tuple[float, Dim]:
        """The size of ``unit`` (``m/s``, ``kWh``, ``step``) in model units, and its dimension."""
        factor, dim = 1.0, [0, 0, 0, 0]
        for position, atom in enumerate(unit.split("/")):
            f, d = self._atom(atom)
            sign = 1 if position == 0 else -1
            factor = factor * f if sign == 1 else factor / f
            dim = [x + sign * y for x, y in zip(dim, d, strict=True)]
        return factor, tuple(dim)  # type: ignore[return-value]

    def _atom(self, atom: str) -> tuple[float, Dim]:
        for dimension in BASE_DIMENSIONS:
            if self.is_custom(dimension) and atom == self.base(dimension):
                return 1.0, _BASE_DIM[dimension]
        if atom not in KNOWN_UNITS:
            raise UnitError(f"unknown unit `{atom}`", unknown=True)
        dim, si = KNOWN_UNITS[atom]
        model_si = 1.0
        for dimension, exponent in zip(BASE_DIMENSIONS, dim, strict=True):
            if not exponent:
                continue
            if self.is_custom(dimension):
                raise UnitError(
                    f"`{atom}` cannot be converted to the model's custom {dimension} unit `{self.base(dimension)}`",
                    help=f"write the value in `{self.base(dimension)}`",
                )
            model_si *= KNOWN_UNITS[self.base(dimension)][1] ** exponent
        return si / model_si, dim

    def describe(self, dim: Dim) -> str:
        """The model unit of a dimension, e.g. ``m/s`` for a speed."""
        top = [self.base(n) for n, e in zip(BASE_DIMENSIONS, dim, strict=True) for _ in range(max(e, 0))]
        bottom = [self.base(n) for n, e in zip(BASE_DIMENSIONS, dim, strict=True) for _ in range(max(-e, 0))]
        text = "*".join(top) or "1"
        return text + ("/" + "/".join(bottom) if bottom else "")


_BASE_DIM = {"time": TIME, "distance": DISTANCE, "energy": ENERGY, "mass": MASS}
