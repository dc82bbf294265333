"""Processing-time distributions shared by every backend, and their registry.

Durations cannot be negative: a normal distribution is clipped at zero, and its
``mean``/``quantile`` are those of the clipped variable, so deterministic
backends and samplers agree on what a duration is.

A distribution is one class: a subclass of :class:`BaseDistribution` with a
``kind: Literal["name"]`` field (the JSON discriminator and, for a call, its
``.spd`` spelling ``name(...)``), its :class:`Param` list, a one-line ``doc``,
validation (:meth:`~BaseDistribution.check`), statistics, sampling and its CDF.
Defining the class registers it; the evaluator, the unparser, the language
server and the MDP discretiser read the registry (:func:`calls`), and the IR's
:data:`Distribution` union is built from it, so nothing else needs to change.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from statistics import NormalDist
from typing import TYPE_CHECKING, Annotated, Any, ClassVar, Final, Literal, Self, TypeAlias, Union

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    SerializationInfo,
    SerializerFunctionWrapHandler,
    ValidatorFunctionWrapHandler,
    WrapSerializer,
    WrapValidator,
)

if TYPE_CHECKING:  # numpy loads only to sample (the front end and `spdl check` never do)
    import numpy as np

#: what a parameter is: a time (a unit after the call applies to it), a probability in [0, 1], or a plain number
TIME: Final = "time"
PROBABILITY: Final = "probability"
PLAIN: Final = "plain"

#: a duration statistic: ``mean``, or a percentile ``pNN`` strictly between 0 and 100 (``p90``, ``p99.5``);
#: the one spelling every command, option and schedule file accepts
STATISTIC: Final = re.compile(r"mean|p(\d{1,2}(?:\.\d+)?)")


def statistic_quantile(which: str) -> float | None:
    """The quantile (in ``(0, 1)``) a statistic names, ``None`` for ``mean``; :class:`ValueError` otherwise."""
    match = STATISTIC.fullmatch(which) if isinstance(which, str) else None
    if match is None or (match.group(1) is not None and float(match.group(1)) <= 0):
        raise ValueError(f"the duration statistic is `mean` or a percentile `pNN` with 0 < NN < 100 "
                         f"(e.g. `p90`, `p99.5`), not `{which}`")
    return None if match.group(1) is None else float(match.group(1)) / 100.0


def check_statistic(which: str) -> str:
    """``which`` if it names a duration statistic (:func:`statistic_quantile`); :class:`ValueError` otherwise."""
    statistic_quantile(which)
    return which


@dataclass(frozen=True, slots=True)
class Param:
    """One argument of a distribution's ``.spd`` call, in order: how it is spelt, checked and stored."""

    name: str
    dim: Literal["time", "probability", "plain"] = TIME
    #: the value when the call leaves it out (only trailing parameters may have one)
    default: float | None = None
    #: the model attribute, when it is not ``name`` (``Normal.mean_``, since ``mean()`` is a method)
    attr: str | None = None


class DistributionError(ValueError):
    """A parameter value that makes no sense; the lowerer reports it as ``code`` at argument ``arg``
    (``None``: the whole call or table)."""

    def __init__(self, code: str, message: str, arg: int | None = None, *, notes: list[str] | None = None,
                 help: str | None = None):
        super().__init__(message)
        self.code, self.message, self.arg, self.notes, self.help = code, message, arg, list(notes or []), help


@dataclass(frozen=True, slots=True)
class Call:
    """How a distribution is written back: ``func(args...)`` (a unit after it applies to its times)."""

    func: str
    args: tuple[float, ...]


#: what :meth:`BaseDistribution.spelling` returns: a number, a ``{value: probability}`` table, or a call
Spelling = float | tuple[tuple[float, float], ...] | Call

#: kind → class, in the order they were defined (the union's and the completion list's order)
_REGISTRY: dict[str, type[BaseDistribution]] = {}


class BaseDistribution(BaseModel):
    """The interface every consumer uses; subclasses with a ``kind`` register themselves."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    #: ``call``: written ``kind(args)``; ``number`` and ``table`` are the constant's and the table's own syntax
    syntax: ClassVar[Literal["call", "number", "table"]] = "call"
    params: ClassVar[tuple[Param, ...]] = ()
    #: the hover and completion text after the signature
    doc: ClassVar[str] = ""

    @classmethod
    def __pydantic_init_subclass__(cls, **kwargs: Any) -> None:
        super().__pydantic_init_subclass__(**kwargs)
        field = cls.model_fields.get("kind")
        if field is None:  # an abstract intermediate
            return
        kind = field.default
        if kind in _REGISTRY and _REGISTRY[kind].__qualname__ != cls.__qualname__:
            raise ValueError(f"a distribution `{kind}` is already registered ({_REGISTRY[kind].__qualname__})")
        _REGISTRY[kind] = cls

    # the language ------------------------------------------------------------
    @classmethod
    def kind_name(cls) -> str:
        return cls.model_fields["kind"].default

    @classmethod
    def arity(cls) -> int | tuple[int, ...]:
        """How many arguments the call takes, as the evaluator's constructor table spells it."""
        required = sum(1 for p in cls.params if p.default is None)
        if required == len(cls.params):
            return required
        return tuple(range(required, len(cls.params) + 1))

    @classmethod
    def signature(cls) -> str:
        """``normal(mean, std)``; optional parameters in brackets: ``f(a[, b])``."""
        required = ", ".join(p.name for p in cls.params if p.default is None)
        optional = "".join(f"[, {p.name}]" for p in cls.params if p.default is not None)
        return f"{cls.kind_name()}({required}{optional})"

    @classmethod
    def hover(cls) -> str:
        return f"`{cls.signature()}`: {cls.doc}"

    @classmethod
    def check(cls, values: list[float]) -> None:
        """Raise :class:`DistributionError` for values that make no sense (here: a negative time)."""
        if any(v < 0 for p, v in zip(cls.params, values, strict=True) if p.dim == TIME):
            raise DistributionError("E301", "a duration must not be negative")

    @classmethod
    def from_args(cls, values: list[float]) -> Self:
        """The distribution of a call's converted arguments (defaults filled in), checked."""
        full = list(values) + [p.default for p in cls.params[len(values):]]
        cls.check(full)  # type: ignore[arg-type]
        return cls(**{p.name: v for p, v in zip(cls.params, full, strict=True)})

    def args(self) -> tuple[float, ...]:
        return tuple(getattr(self, p.attr or p.name) for p in self.params)

    def spelling(self) -> Spelling:
        """How ``.spd`` writes this distribution (the unparser and hover render it)."""
        return Call(self.kind_name(), self.args())

    # statistics and sampling ---------------------------------------------------
    def mean(self) -> float:
        raise NotImplementedError

    def quantile(self, q: float) -> float:
        raise NotImplementedError

    def sample(self, rng: np.random.Generator) -> float:
        """By inversion; a subclass with a better sampler overrides it."""
        return self.quantile(float(rng.random()))

    @property
    def is_deterministic(self) -> bool:
        return False

    def statistic(self, which: str) -> float:
        """``mean`` or ``pNN`` (a quantile in percent, :data:`STATISTIC`)."""
        q = statistic_quantile(which)
        return self.mean() if q is None else self.quantile(q)

    # what the MDP discretiser needs ---------------------------------------------
    def atoms(self) -> list[tuple[float, float]] | None:
        """``[(value, probability)]`` for a distribution with finitely many values, else None (use :meth:`cdf`)."""
        return None

    def cdf(self, x: float) -> float:
        """``P(X <= x)`` of the (clipped) variable, for a continuous distribution."""
        raise TypeError(f"no discretisation for {type(self).__name__}")

    def support(self) -> tuple[float, float]:
        """Where the mass of the clipped variable lies, ``(low, high)``; by default from the quantiles."""
        return max(0.0, self.quantile(0.0)), max(0.0, self.quantile(1 - 1e-12))


def registered() -> tuple[type[BaseDistribution], ...]:
    """Every distribution class, in definition order."""
    return tuple(_REGISTRY.values())


def calls() -> dict[str, type[BaseDistribution]]:
    """The distributions written as calls, by their ``.spd`` name."""
    return {kind: cls for kind, cls in _REGISTRY.items() if cls.syntax == "call"}


def unregister(kind: str) -> None:
    """Forget a distribution (for tests that define one)."""
    _REGISTRY.pop(kind, None)


class Constant(BaseDistribution):
    kind: Literal["constant"] = "constant"
    value: float

    syntax: ClassVar = "number"
    params: ClassVar = (Param("value"),)
    doc: ClassVar = "a fixed duration"

    def spelling(self) -> Spelling:
        return self.value

    def mean(self) -> float:
        return self.value

    def quantile(self, q: float) -> float:
        return self.value

    def sample(self, rng: np.random.Generator) -> float:
        return self.value

    @property
    def is_deterministic(self) -> bool:
        return True

    def atoms(self) -> list[tuple[float, float]]:
        return [(self.value, 1.0)]


class Normal(BaseDistribution):
    kind: Literal["normal"] = "normal"
    mean_: float = Field(alias="mean")
    std: float

    model_config = ConfigDict(frozen=True, extra="forbid", populate_by_name=True, serialize_by_alias=True)
    params: ClassVar = (Param("mean", attr="mean_"), Param("std"))
    doc: ClassVar = "a normally distributed duration (clipped at zero)"

    @classmethod
    def check(cls, values: list[float]) -> None:
        mu, sigma = values
        if sigma < 0:
            raise DistributionError(
                "E301", f"the standard deviation of a normal distribution must not be negative, found {sigma:g}", 1)
        if mu < 0:
            raise DistributionError("E301", f"a duration's mean must not be negative, found {mu:g}", 0)

    def mean(self) -> float:
        mu, sigma = self.mean_, self.std
        if sigma == 0:
            return max(0.0, mu)
        z = mu / sigma
        phi = math.exp(-0.5 * z * z) / math.sqrt(2 * math.pi)
        return mu * NormalDist().cdf(z) + sigma * phi

    def quantile(self, q: float) -> float:
        if self.std == 0:
            return max(0.0, self.mean_)
        q = min(max(q, 1e-12), 1 - 1e-12)
        return max(0.0, NormalDist(self.mean_, self.std).inv_cdf(q))

    def sample(self, rng: np.random.Generator) -> float:
        return max(0.0, float(rng.normal(self.mean_, self.std)))

    @property
    def is_deterministic(self) -> bool:
        return self.std == 0

    def cdf(self, x: float) -> float:
        return 0.0 if x < 0 else NormalDist(self.mean_, self.std).cdf(x)

    def support(self) -> tuple[float, float]:
        return max(0.0, self.mean_ - 40 * self.std), max(0.0, self.mean_ + 40 * self.std)


class Uniform(BaseDistribution):
    kind: Literal["uniform"] = "uniform"
    low: float
    high: float

    params: ClassVar = (Param("low"), Param("high"))
    doc: ClassVar = "a uniformly distributed duration"

    @classmethod
    def check(cls, values: list[float]) -> None:
        super().check(values)
        low, high = values
        if low > high:
            raise DistributionError("E301", f"uniform(a, b) needs a <= b, found {low:g} > {high:g}")

    def mean(self) -> float:
        return (self.low + self.high) / 2

    def quantile(self, q: float) -> float:
        return self.low + q * (self.high - self.low)

    def sample(self, rng: np.random.Generator) -> float:
        return float(rng.uniform(self.low, self.high))

    @property
    def is_deterministic(self) -> bool:
        return self.low == self.high

    def cdf(self, x: float) -> float:
        return min(1.0, max(0.0, (x - self.low) / (self.high - self.low)))

    def support(self) -> tuple[float, float]:
        return max(0.0, self.low), max(0.0, self.high)


class Triangular(BaseDistribution):
    kind: Literal["triangular"] = "triangular"
    low: float
    mode: float
    high: float

    params: ClassVar = (Param("low"), Param("mode"), Param("high"))
    doc: ClassVar = "a triangular distribution"

    @classmethod
    def check(cls, values: list[float]) -> None:
        super().check(values)
        low, mode, high = values
        if not low <= mode <= high:
            raise DistributionError("E301", f"triangular(a, mode, b) needs a <= mode <= b, found {low:g}, {mode:g}, {high:g}")

    def mean(self) -> float:
        return (self.low + self.mode + self.high) / 3

    def quantile(self, q: float) -> float:
        a, c, b = self.low, self.mode, self.high
        if b == a:
            return a
        split = (c - a) / (b - a)
        if q < split:
            return a + math.sqrt(q * (b - a) * (c - a))
        return b - math.sqrt((1 - q) * (b - a) * (b - c))

    def sample(self, rng: np.random.Generator) -> float:
        if self.low == self.high:
            return self.low
        return float(rng.triangular(self.low, self.mode, self.high))

    @property
    def is_deterministic(self) -> bool:
        return self.low == self.high

    def cdf(self, x: float) -> float:
        a, c, b = self.low, self.mode, self.high
        if x <= a:
            return 0.0
        if x >= b:
            return 1.0
        if x <= c:
            return (x - a) ** 2 / ((b - a) * (c - a))
        return 1.0 - (b - x) ** 2 / ((b - a) * (b - c))

    def support(self) -> tuple[float, float]:
        return max(0.0, self.low), max(0.0, self.high)


class Discrete(BaseDistribution):
    kind: Literal["discrete"] = "discrete"
    values: list[float]
    probabilities: list[float]

    syntax: ClassVar = "table"
    doc: ClassVar = "a discrete table `{value: probability, ...}`"

    @classmethod
    def from_table(cls, values: list[float], probabilities: list[float]) -> Discrete:
        """The table's distribution, checked: at least one entry, probabilities summing to 1 (within 1e-9)."""
        if not values:
            raise DistributionError("E301", "a discrete table needs at least one entry")
        total = sum(probabilities)
        if abs(total - 1.0) > 1e-9:
            raise DistributionError("E303", f"the probabilities of this table sum to {total:g}, not 1",
                                    notes=[" + ".join(f"{p:g}" for p in probabilities) + f" = {total:g}"],
                                    help="adjust them so they add up to 1")
        return cls(values=values, probabilities=probabilities)

    def spelling(self) -> Spelling:
        return tuple(zip(self.values, self.probabilities, strict=True))

    def mean(self) -> float:
        return float(sum(v * p for v, p in zip(self.values, self.probabilities, strict=True)))

    def quantile(self, q: float) -> float:
        acc = 0.0
        for v, p in sorted(zip(self.values, self.probabilities, strict=True)):
            acc += p
            if acc >= q - 1e-12:
                return v
        return max(self.values)

    def sample(self, rng: np.random.Generator) -> float:
        import numpy as np

        p = np.asarray(self.probabilities, dtype=float)
        return float(self.values[int(rng.choice(len(self.values), p=p / p.sum()))])

    @property
    def is_deterministic(self) -> bool:
        return len({v for v, p in zip(self.values, self.probabilities, strict=True) if p > 0}) <= 1

    def atoms(self) -> list[tuple[float, float]]:
        return list(zip(self.values, self.probabilities, strict=True))


# the IR's field type ----------------------------------------------------------------
#: the kinds the union below was built with; a distribution defined later is validated and dumped by its own class
_BUILT = frozenset(_REGISTRY)


def _validate_late(value: Any, handler: ValidatorFunctionWrapHandler) -> Any:
    kind = value.get("kind") if isinstance(value, dict) else getattr(value, "kind", None)
    cls = _REGISTRY.get(kind) if isinstance(kind, str) and kind not in _BUILT else None
    if cls is None:
        return handler(value)
    return value if type(value) is cls else cls.model_validate(value)


def _serialize_late(value: Any, handler: SerializerFunctionWrapHandler, info: SerializationInfo) -> Any:
    if getattr(value, "kind", None) in _BUILT or not isinstance(value, BaseDistribution):
        return handler(value)
    return value.model_dump(mode=info.mode, by_alias=info.by_alias)


#: any registered distribution, discriminated by ``kind`` (its JSON Schema is the union of the built-in ones)
if TYPE_CHECKING:
    # the union is built at run time from the registry; statically it is the interface every member implements
    Distribution: TypeAlias = BaseDistribution
else:
    Distribution = Annotated[
        Union[tuple(_REGISTRY.values())],  # noqa: UP007 - a union built from the registry
        Field(discriminator="kind"),
        WrapValidator(_validate_late),
        WrapSerializer(_serialize_late),
    ]
