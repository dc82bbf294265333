"""The backend registry, plugins from entry points, and the json target."""

from __future__ import annotations

import io
import json

import pytest

import spdl
from spdl import backends
from spdl.backends.json_target import JsonBackend

EXAMPLE = "examples/block_and_post.spd"


@pytest.fixture
def registry():
    """Leave the registry (and the plugin state) as the test found it."""
    saved = dict(backends._registry), list(backends._load_errors), backends._plugins_loaded, dict(backends._methods)
    yield backends
    backends._registry.clear()
    backends._registry.update(saved[0])
    backends._methods.clear()
    backends._methods.update(saved[3])
    backends._load_errors[:] = saved[1]
    backends._plugins_loaded = saved[2]


@pytest.fixture
def model(root):
    return spdl.load(root / EXAMPLE)


class Echo(backends.TextBackend):
    name = "echo"
    description = "the model's name"
    suffixes = (".txt",)

    def compile(self, model, options):
        return f"{model.name} {sorted(options.items())}"


class FakeEntryPoint:
    def __init__(self, name, value, load):
        self.name, self.value, self._load = name, value, load

    def load(self):
        return self._load()


def test_json_is_built_in_and_first():
    assert backends.available()[0] == "json"
    assert isinstance(backends.get("json"), JsonBackend)


def test_cpsat_is_built_in_after_json():
    from spdl.backends.cpsat_target import CpsatBackend

    assert backends.available()[:2] == ["json", "cpsat"]
    backend = backends.get("cpsat")
    assert isinstance(backend, CpsatBackend)
    assert isinstance(backend, backends.Backend)
    assert backend.suffixes == (".pb", ".pbtxt")


def test_cpsat_target_compiles_and_writes(model, tmp_path):
    backend = backends.get("cpsat")
    compiled = backend.compile(model, {"duration": "p90", "warm_start": "false"})
    summary = backend.summary(compiled)
    assert summary["duration"] == "p90" and summary["jobs"] == 3 and summary["robots"] == 2
    assert summary["variables"] > 0 and summary["constraints"] > 0 and summary["objective"] == ["makespan"]
    assert summary["warm_start"] is None
    backend.write(compiled, tmp_path / "m.pbtxt")
    text = (tmp_path / "m.pbtxt").read_text(encoding="utf-8")
    assert text.startswith("variables {") and "objective" in text
    backend.write(compiled, str(tmp_path / "m.pb"))
    binary = (tmp_path / "m.pb").read_bytes()
    assert binary and binary != text.encode()
    stream = io.StringIO()
    backend.write(compiled, stream)
    assert stream.getvalue() == text
    raw = io.BytesIO()
    backend.write(compiled, raw)
    assert raw.getvalue() == binary
    with pytest.raises(backends.OptionError, match="`.pb`"):
        backend.write(compiled, tmp_path / "m.lp")


def test_cpsat_target_options(model):
    backend = backends.get("cpsat")
    for bad in ({"colour": "red"}, {"duration": "p100"}, {"duration": "median"}, {"objective": "speed"},
                {"warm_start": "maybe"}, {"improve_seconds": "-1"}, {"seed": "x"}):
        with pytest.raises(backends.OptionError):
            backend.compile(model, bad)
    compiled = backend.compile(model, {"objective": "travel,makespan", "seed": "3", "improve_seconds": "0"})
    assert backend.summary(compiled)["objective"] == ["travel", "makespan"]


def test_unknown_target_suggests_a_close_name():
    with pytest.raises(backends.UnknownBackendError) as info:
        backends.get("jsno")
    assert "unknown target `jsno`; did you mean `json`?" in str(info.value)
    assert isinstance(info.value, LookupError)


def test_backends_satisfy_the_protocol():
    json_backend = backends.get("json")
    assert isinstance(json_backend, backends.Backend)
    assert json_backend.suffixes == (".json",)
    assert json_backend.description


def test_json_target_is_model_dump_json(model, tmp_path):
    backend = backends.get("json")
    result = backend.compile(model, {})
    assert result == model.model_dump_json(indent=2)
    assert spdl.Model.model_validate_json(result).model_dump() == model.model_dump()

    path = tmp_path / "out.json"
    backend.write(result, path)
    assert path.read_text(encoding="utf-8") == result + "\n"
    backend.write(result, str(tmp_path / "again.json"))
    assert (tmp_path / "again.json").read_text(encoding="utf-8") == result + "\n"

    text = io.StringIO()
    backend.write(result, text)
    assert text.getvalue() == result + "\n"
    raw = io.BytesIO()
    backend.write(result, raw)
    assert raw.getvalue() == (result + "\n").encode()


def test_json_target_options(model):
    backend = backends.get("json")
    one_line = backend.compile(model, {"indent": "0"})
    assert "\n" not in one_line
    assert json.loads(one_line) == json.loads(backend.compile(model, {}))
    assert backend.compile(model, {"indent": 4}).startswith('{\n    "name"')
    with pytest.raises(backends.OptionError, match="no option `colour`"):
        backend.compile(model, {"colour": "red"})
    with pytest.raises(backends.OptionError):
        backend.compile(model, {"indent": "wide"})
    with pytest.raises(backends.OptionError):
        backend.compile(model, {"indent": -1})


def test_register_get_and_order(registry, model):
    echo = registry.register(Echo())
    assert registry.available()[-1] == "echo"
    assert registry.get("echo") is echo
    assert registry.get("echo").compile(model, {"a": "1"}) == "block_and_post [('a', '1')]"
    registry.register(echo)  # the same object again is fine
    with pytest.raises(ValueError, match="already registered"):
        registry.register(Echo())
    replacement = registry.register(Echo(), replace=True)
    assert registry.get("echo") is replacement
    registry.unregister("echo")
    assert "echo" not in registry.available()


def test_register_rejects_non_backends(registry):
    with pytest.raises(TypeError, match="not a backend"):
        registry.register(object())  # type: ignore[arg-type]

    class Nameless(Echo):
        name = ""

    with pytest.raises(TypeError, match="name"):
        registry.register(Nameless())


def test_plugins_load_from_entry_points_and_failures_are_reported(registry):
    def broken():
        raise ImportError("No module named 'ortools_extra'")

    class JsonImpostor(Echo):
        name = "json"

    found = [
        FakeEntryPoint("echo", "pkg.mod:Echo", lambda: Echo),  # a class
        FakeEntryPoint("broken", "pkg.broken:Backend", broken),
        FakeEntryPoint("junk", "pkg.junk:thing", lambda: 42),
        FakeEntryPoint("impostor", "pkg.imp:JsonImpostor", lambda: JsonImpostor()),
        FakeEntryPoint("factory", "pkg.fac:make", lambda: (lambda: type("F", (Echo,), {"name": "fac"})())),
    ]
    errors = registry.load_plugins(lambda: found, force=True)
    assert registry.get("echo").name == "echo"
    assert registry.get("fac").name == "fac"
    assert isinstance(registry.get("json"), JsonBackend)  # built-ins win
    by_name = {e.entry_point: e for e in errors}
    assert set(by_name) == {"broken", "junk", "impostor"}
    assert "ImportError: No module named 'ortools_extra'" in str(by_name["broken"])
    assert "pkg.broken:Backend" in str(by_name["broken"])
    assert "not a backend" in by_name["junk"].reason
    assert "already registered" in by_name["impostor"].reason
    assert registry.load_errors() == errors
    # loaded once: a second call does not load again
    assert registry.load_plugins(lambda: pytest.fail("loaded twice")) == errors


def test_a_broken_entry_point_listing_does_not_break_builtins(registry):
    def explode():
        raise RuntimeError("bad metadata")

    errors = registry.load_plugins(explode, force=True)
    assert "bad metadata" in str(errors[0])
    assert registry.available()[0] == "json"


def test_real_entry_point_group_loads_cleanly(registry):
    registry._plugins_loaded = False
    registry._load_errors.clear()
    assert registry.load_plugins() == []
    assert "json" in registry.available()


# ------------------------------------------------------------- typed options, methods
def test_options_are_typed_and_converted_once():
    settings = backends.parse_options(backends.get("cpsat"), ["warm_start=no", "objective=travel,makespan", "seed=4"])
    assert settings.warm_start is False and settings.objective == ["travel", "makespan"] and settings.seed == 4
    assert backends.parse_options(backends.get("cpsat"), settings) is settings
    assert backends.parse_options(backends.get("mdp"), {"force": "yes"}).force is True
    with pytest.raises(backends.OptionError) as info:
        backends.parse_options(backends.get("gym"), ["querry=event"])
    assert "no option `querry`" in str(info.value) and "query" in str(info.value) and "step (default)" in str(info.value)
    with pytest.raises(backends.OptionError, match="KEY=VALUE"):
        backends.parse_options(backends.get("json"), ["indent"])
    # a plugin without typed options gets a dict of strings
    assert backends.parse_options(Echo(), ["a=1"]) == {"a": "1"}


def test_every_builtin_target_has_typed_options_and_accepts():
    for backend in backends.backends():
        assert issubclass(backend.Options, backends.BackendOptions), backend.name
        assert backend.accepts(spdl.loads("")) == []
        assert all(help_text for _, help_text in backends.options_of(backend)), backend.name


def test_solve_methods_are_registered(model):
    assert backends.methods() == ["cpsat", "greedy", "ect", "random"]
    assert backends.get_method("cpsat") is backends.get("cpsat")
    for name in ("greedy", "ect", "random"):
        method = backends.get_method(name)
        assert isinstance(method, backends.Method) and method.solve(model, {"seed": 1}).method == name
    with pytest.raises(backends.UnknownBackendError, match="unknown method `ectt`; did you mean `ect`"):
        backends.get_method("ectt")


def test_a_method_only_plugin_and_what_a_target_refuses(registry, model):
    from spdl.diagnostics import Diagnostic

    class Nothing:
        name = "nothing"
        description = "no schedule at all"

        def solve(self, model, options):
            raise AssertionError

    registry.register(Nothing())
    assert "nothing" in registry.methods() and "nothing" not in registry.available()
    registry.unregister("nothing")

    class Picky(Echo):
        name = "picky"

        def accepts(self, model):
            return [Diagnostic("E606", "picky does not take robots")] if model.robots else []

    registry.register(Picky())
    with pytest.raises(spdl.SpdlError) as info:
        spdl.compile(model, "picky")
    assert info.value.diagnostics[0].code == "E606"
    assert spdl.compile(spdl.loads(""), "picky") == "None []"
