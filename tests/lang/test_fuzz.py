"""Fuzzing the front end: mutated examples must only ever yield diagnostics.

Thousands of seeded mutations (token deletions, insertions, swaps, truncation,
random bytes, deep nesting) of the bundled examples: the API raises nothing but
``SpdlError``, ``check`` raises nothing at all, and the CLI exits 0 or 1 without
a traceback.
"""

from __future__ import annotations

import contextlib
import io
import random
import re
from pathlib import Path

import pytest

import spdl

EXAMPLES = sorted(p for p in Path(__file__).resolve().parents[2].joinpath("examples").glob("*.spd"))
TOKEN = re.compile(r'"[^"\n]*"|//[^\n]*|/\*.*?\*/|[A-Za-z_][A-Za-z0-9_]*|[0-9.]+|<->|->|\.\.=?|[=!<>]=|\s+|.', re.S)
SNIPPETS = [
    "{", "}", "(", ")", "[", "]", ";", ",", "->", "<->", "..", "=", ":", ".", "robot", "job", "plan", "for", "if",
    "else", "param", "include", "by", "on", "can", "state", "1e308", "1e999", "0", "-1", "\"x", "/*", "*/", "//",
    "normal(1, -1)", "{1: 0.5}", "type(x)", "grid(0, 0)", "x[1][2]", "^", "%", "/", "0..100000000",
    "\u00e9", "\x00", "\ud7ff", "\t", "\n",
]


def _mutate(text: str, rng: random.Random) -> str:
    tokens = TOKEN.findall(text)
    kind = rng.randrange(8)
    if not tokens:
        return text
    i = rng.randrange(len(tokens))
    if kind == 0:  # delete a few tokens
        del tokens[i : i + rng.randint(1, 3)]
    elif kind == 1:  # insert a snippet
        tokens.insert(i, rng.choice(SNIPPETS))
    elif kind == 2:  # swap two tokens
        j = rng.randrange(len(tokens))
        tokens[i], tokens[j] = tokens[j], tokens[i]
    elif kind == 3:  # truncate
        return text[: rng.randrange(len(text) + 1)]
    elif kind == 4:  # random bytes
        raw = bytearray(text.encode())
        for _ in range(rng.randint(1, 8)):
            raw[rng.randrange(len(raw))] = rng.randrange(256)
        return raw.decode("utf-8", errors="replace")
    elif kind == 5:  # deep nesting
        depth = rng.choice([10, 70, 300, 3000])
        opener, closer = rng.choice([("(", ")"), ("[", "]"), ("{", "}"), ("-", ""), ("not ", "")])
        tokens.insert(i, opener * depth + "1" + closer * depth)
    elif kind == 6:  # duplicate a statement-sized slice
        j = min(len(tokens), i + rng.randint(1, 40))
        tokens[j:j] = tokens[i:j]
    else:  # replace a number or a name
        tokens[i] = rng.choice(["0", "-0", "1e300", "999999999999", "nan", "inf", "x", "strut[99]", "pi"])
    return "".join(tokens)


def _examples() -> list[tuple[str, str]]:
    return [(p.name, p.read_text(encoding="utf-8")) for p in EXAMPLES]


def test_there_are_examples_to_fuzz():
    assert len(EXAMPLES) >= 1


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(6))
def test_api_only_raises_spdl_error(seed: int):
    rng = random.Random(seed)
    examples = _examples()
    for _ in range(500):
        name, text = rng.choice(examples)
        mutated = _mutate(text, rng)
        if rng.random() < 0.3:
            mutated = _mutate(mutated, rng)
        try:
            spdl.loads(mutated, filename=name)
        except spdl.SpdlError as error:
            assert error.diagnostics, "an SpdlError always carries diagnostics"
            for d in error.diagnostics:
                assert d.code in spdl.diagnostics.CODES, d
                assert "__ANON" not in d.message and "SEMICOLON" not in d.message, d.message
        diagnostics = spdl.check(mutated, filename=name)
        assert all(d.code in spdl.diagnostics.CODES for d in diagnostics)


@pytest.mark.slow
def test_cli_never_prints_a_traceback(tmp_path):
    cli = pytest.importorskip("spdl.cli")
    rng = random.Random(1234)
    examples = _examples()
    path = tmp_path / "fuzz.spd"
    for _ in range(300):
        name, text = rng.choice(examples)
        path.write_text(_mutate(text, rng), encoding="utf-8")
        out, err = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = cli.main(["check", str(path), "--format", rng.choice(["text", "json"])])
        output = out.getvalue() + err.getvalue()
        assert code in (0, 1), output
        assert "Traceback" not in output and "internal error" not in output, output
