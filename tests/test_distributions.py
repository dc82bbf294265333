import math

import numpy as np
import pytest
from pydantic import TypeAdapter

from spdl.distributions import Constant, Discrete, Distribution, Normal, Triangular, Uniform


def test_means_and_quantiles():
    assert Constant(value=3).mean() == 3
    assert Uniform(low=2, high=4).mean() == 3 and Uniform(low=2, high=4).quantile(0.25) == 2.5
    assert Triangular(low=0, mode=3, high=6).mean() == 3
    assert Triangular(low=0, mode=3, high=6).quantile(0.5) == pytest.approx(3)
    assert Discrete(values=[1, 5], probabilities=[0.25, 0.75]).mean() == 4
    assert Discrete(values=[1, 5], probabilities=[0.25, 0.75]).quantile(0.2) == 1
    assert Normal(mean=10, std=2).quantile(0.9) == pytest.approx(12.563, abs=1e-3)


def test_normal_is_clipped_at_zero():
    n = Normal(mean=0, std=1)
    assert n.mean() == pytest.approx(0.3989, abs=1e-4)  # E[max(0, X)] = sigma * phi(0)
    rng = np.random.default_rng(0)
    samples = [n.sample(rng) for _ in range(20000)]
    assert min(samples) == 0 and np.mean(samples) == pytest.approx(n.mean(), abs=0.02)


def test_statistic_names():
    u = Uniform(low=0, high=10)
    assert u.statistic("mean") == 5 and u.statistic("p90") == 9
    with pytest.raises(ValueError):
        u.statistic("median")


def test_json_round_trip_with_discriminator():
    adapter = TypeAdapter(Distribution)
    for d in (Constant(value=1), Normal(mean=1, std=0.5), Uniform(low=1, high=2), Triangular(low=1, mode=2, high=3),
              Discrete(values=[1, 2], probabilities=[0.5, 0.5])):
        assert adapter.validate_json(adapter.dump_json(d)) == d
    assert adapter.dump_python(Normal(mean=1, std=0.5)) == {"kind": "normal", "mean": 1.0, "std": 0.5}


# ------------------------------------------------------------- the registry: a new distribution is one class

MODEL = """
operation grasp;
point home { at = (0, 0); }
robot r { at = home; can grasp = shifted_exponential(1, 0.5) min, minor(0.1, bernoulli_delay(20, 0.25) s); }
job j { plan { grasp } }
"""


@pytest.fixture
def toys():
    """Two distributions defined here and nowhere else: every consumer must find them through the registry."""
    from typing import ClassVar, Literal

    from spdl.distributions import PROBABILITY, BaseDistribution, DistributionError, Param, unregister

    class ShiftedExponential(BaseDistribution):
        kind: Literal["shifted_exponential"] = "shifted_exponential"
        shift: float
        scale: float

        params: ClassVar = (Param("shift"), Param("scale", default=1.0))
        doc: ClassVar = "`shift` plus an exponential duration of mean `scale`"

        @classmethod
        def check(cls, values):
            super().check(values)
            if values[1] == 0:
                raise DistributionError("E301", "the scale of a shifted exponential must be positive", 1)

        def mean(self):
            return self.shift + self.scale

        def quantile(self, q):
            return self.shift - self.scale * math.log1p(-min(q, 1 - 1e-12))

        def cdf(self, x):
            return 0.0 if x < self.shift else -math.expm1(-(x - self.shift) / self.scale)

    class BernoulliDelay(BaseDistribution):
        """``value`` with probability ``p``, else nothing: a probability parameter and a finite support."""

        kind: Literal["bernoulli_delay"] = "bernoulli_delay"
        value: float
        p: float

        params: ClassVar = (Param("value"), Param("p", PROBABILITY))
        doc: ClassVar = "`value` with probability `p`, else none"

        def mean(self):
            return self.value * self.p

        def quantile(self, q):
            return self.value if q > 1 - self.p else 0.0

        def atoms(self):
            return [(0.0, 1 - self.p), (self.value, self.p)]

    yield ShiftedExponential, BernoulliDelay
    unregister("shifted_exponential")
    unregister("bernoulli_delay")


def test_a_registered_distribution_parses_evaluates_prints_and_round_trips(toys):
    import spdl
    from spdl import ir

    shifted, bernoulli = toys
    model = spdl.loads(MODEL)
    ability = model.robots[0].abilities[0]
    assert ability.duration == shifted(shift=60, scale=30)  # the unit applies to both times
    assert ability.minor.delay == bernoulli(value=20, p=0.25)  # ... and not to a probability
    d = ability.duration
    assert d.mean() == 90 and d.statistic("p50") == pytest.approx(60 + 30 * math.log(2))
    rng = np.random.default_rng(0)
    assert np.mean([d.sample(rng) for _ in range(20000)]) == pytest.approx(90, rel=0.02)

    text = spdl.dumps(model)
    assert "shifted_exponential(60, 30)" in text and "bernoulli_delay(20, 0.25)" in text
    assert spdl.loads(text).model_dump() == model.model_dump()
    assert ir.Model.model_validate_json(model.model_dump_json()) == model
    assert model.model_dump()["robots"][0]["abilities"][0]["duration"] == {"kind": "shifted_exponential", "shift": 60.0,
                                                                          "scale": 30.0}
    assert spdl.loads(MODEL.replace("shifted_exponential(1, 0.5) min", "shifted_exponential(4)")) \
        .robots[0].abilities[0].duration == shifted(shift=4, scale=1)  # the default


@pytest.mark.parametrize("call, code, message", [
    ("shifted_exponential(1, 0)", "E301", "the scale of a shifted exponential must be positive"),
    ("shifted_exponential(-1, 2)", "E301", "a duration must not be negative"),
    ("shifted_exponential(1, 2, 3)", "E204", "`shifted_exponential` takes 1 or 2 arguments, found 3"),
    ("shifted_exponential(1 m)", "E201", "expected a time, found a distance"),
    ("bernoulli_delay(5, 2)", "E302", "probability 2 is outside [0, 1]"),
    ("nomral(1, 2)", "E101", "unknown function `nomral`"),
])
def test_a_registered_distribution_is_checked(toys, call, code, message):
    import spdl

    diagnostics = spdl.check(MODEL.replace("shifted_exponential(1, 0.5) min", call))
    assert [(x.code, x.message) for x in diagnostics] == [(code, message)]
    if call.startswith("shifted_exponential(1, 0)"):
        assert diagnostics[0].span.column == MODEL.split("\n")[3].index("shifted_exponential") + 24  # at the argument


def test_a_registered_distribution_discretises(toys):
    import spdl
    from spdl.mdp import discretise

    ability = spdl.loads(MODEL).robots[0].abilities[0]
    p = discretise.pmf(ability.duration, 1.0)
    assert p.sum() == pytest.approx(1) and p[:60].sum() == 0
    assert discretise.mean(p) == pytest.approx(90, abs=0.1)
    delay = discretise.pmf(ability.minor.delay, 5.0, at_least_one=False)
    assert delay.tolist() == [0.75, 0, 0, 0, 0.25]


def test_a_registered_distribution_shows_in_hover_and_completion(toys):
    pytest.importorskip("pygls")
    from spdl.lsp import completion, hover
    from spdl.lsp.project import Project, path_to_uri

    path = "/tmp/toy.spd"
    project = Project()
    project.open(path_to_uri(path), MODEL)
    analysis = project.analysis(path)
    assert analysis is not None and analysis.compilation.ok
    line = MODEL.split("\n")[3]
    value = hover.hover(analysis, path, 4, line.index("shifted_exponential") + 2).contents.value
    assert value.startswith("`shifted_exponential(shift[, scale])`: `shift` plus an exponential duration of mean `scale`")
    value = hover.hover(analysis, path, 4, line.index("robot r") + 7).contents.value
    assert "| `grasp` | shifted_exponential(60, 30) s | 90 s |" in value and "bernoulli_delay(20, 0.25) s" in value
    text = MODEL + "robot q { can grasp = "
    items = {i.label: i for i in completion.complete(analysis, path, text, len(text), text.count("\n") + 1, 23)}
    assert items["shifted_exponential"].detail == "constructor"
    assert "exponential duration" in items["shifted_exponential"].documentation.value


def test_the_registry_lists_the_built_in_distributions_in_order():
    from spdl.distributions import calls, registered

    assert [c.kind_name() for c in registered()] == ["constant", "normal", "uniform", "triangular", "discrete"]
    assert list(calls()) == ["normal", "uniform", "triangular"]
    assert Normal.signature() == "normal(mean, std)" and Uniform.arity() == 2


STATISTICS = ["mean", "p1", "p50", "p90", "p99", "p99.5", "p0.5", "p05", "p0", "p00", "p0.0", "p100", "p", "pp",
              "P90", "p 90", "p90.", "p-1", "median", "", "mean "]


@pytest.mark.parametrize("which", STATISTICS)
def test_every_entry_point_accepts_the_same_duration_statistics(which):
    """One spelling of a duration statistic: solve and compile options, the CLI, schedule files, the gym env and
    the distributions themselves accept and refuse the same strings (p99.5 was refused by `solve` and accepted
    in a schedule file)."""
    import argparse

    from pydantic import ValidationError

    from spdl.backends.base import SolveOptions
    from spdl.backends.cpsat_target import CpsatOptions
    from spdl.cli.common import duration_arg
    from spdl.distributions import statistic_quantile
    from spdl.scheduling.schedule import check_duration

    def accepts(check) -> bool:
        try:
            check()
        except (ValueError, ValidationError, argparse.ArgumentTypeError):
            return False
        return True

    verdicts = {
        "rule": accepts(lambda: statistic_quantile(which)),
        "solve": accepts(lambda: SolveOptions(duration=which)),
        "compile": accepts(lambda: CpsatOptions(duration=which)),
        "cli": accepts(lambda: duration_arg(which)),
        "schedule": accepts(lambda: check_duration(which)),
        "distribution": accepts(lambda: Uniform(low=0, high=10).statistic(which)),
    }
    assert len(set(verdicts.values())) == 1, verdicts
    assert verdicts["rule"] == (which in {"mean", "p1", "p50", "p90", "p99", "p99.5", "p0.5", "p05"})
    if verdicts["rule"] and which != "mean":
        assert Uniform(low=0, high=10).statistic(which) == pytest.approx(float(which[1:]) / 10)
