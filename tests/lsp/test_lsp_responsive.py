"""Checks run off the message loop: requests answer while a big model compiles, and a newer
version supersedes a check in flight (its result is never published)."""

from __future__ import annotations

import asyncio
import time

import pytest

pytest.importorskip("pygls")

from lsp_session import run_lsp, uri_of  # noqa: E402

from spdl.lsp.server import DEBOUNCE  # noqa: E402

#: a big model's check may take this long on a loaded 2-core machine
SLOW = 120


def big_model(pairs: int) -> str:
    """Seven lines per pair (as bench/parse.py writes them): 2,858 pairs are 20,000 lines."""
    out = [
        "operation grasp, hold, weld;",
        "point depot { at = (0, 0); }",
        "robot arm1 { type = arm; at = depot; speed = 0.5 m/s; can grasp = normal(20, 2) s; can hold = 1 s; }",
        "robot welder1 { type = welder; at = (5, 5); speed = 0.2 m/s; can weld = uniform(35, 45) s, minor(0.1, 5 s); }",
    ]
    for i in range(pairs):
        out.append(f"point site_{i} {{ at = ({i % 100}, {i // 100}); }}")
        out.append(f"component strut_{i} {{ type = strut; start = depot; goal = site_{i}; weight = 12 kg; }}")
        out.append(f"joint node_{i} {{ type = weld; at = site_{i}; joins = [strut_{i}]; }}")
        out.append(f"job move_{i} {{ move = strut_{i}; plan {{ grasp }} }}")
        out.append(f"job fix_{i} {{ affix = node_{i}; plan fast {{ hold, weld }} plan solo {{ weld by type(welder) }} }}")
        out.append(f"precedence move_{i} -> fix_{i};")
        out.append(f"precedence fix_{i} -> move_{i + 1};" if i + 1 < pairs else "// end")
    return "\n".join(out) + "\n"


@pytest.mark.slow
def test_requests_answer_during_a_long_check_and_the_newest_version_wins(tmp_path):
    path = tmp_path / "big.spd"
    text = big_model(2858)
    assert text.count("\n") >= 20_000
    # version 3: one unknown operation at the end
    broken = text + "job extra { plan { grab } }\n"
    figures: dict[str, float] = {}

    async def scenario(s):
        uri = uri_of(path)
        start = time.perf_counter()
        s.send_open(path, text)
        # nothing is checked yet: completion still offers the keywords, hover has nothing to say
        items = await s.completion(path, 4, 0)
        figures["completion"] = time.perf_counter() - start
        assert "robot" in {i.label for i in items}
        asked = time.perf_counter()
        assert await s.hover(path, 2, 7) is None
        figures["hover"] = time.perf_counter() - asked
        assert await s.next_diagnostics(uri, 0, timeout=SLOW) == []
        figures["open → diagnostics"] = s.published_at[uri][0] - start
        assert s.published[uri][0].version == 1
        assert figures["hover"] < figures["open → diagnostics"] / 5
        assert figures["completion"] < figures["open → diagnostics"] / 5
        # the hover that follows the diagnostics sees that model (it waits for its caches)
        h = await asyncio.wait_for(s.client.text_document_hover_async(_hover(path, 2, 7)), SLOW)
        assert "robot arm1" in h.contents.value

        # version 2; once its check runs, a hover answers from version 1 at once
        s.send_change(uri, text + "// an edit\n")
        await asyncio.sleep(DEBOUNCE + 0.5)
        asked = time.perf_counter()
        h = await s.hover(path, 2, 7)
        figures["hover during the check"] = time.perf_counter() - asked
        assert "robot arm1" in h.contents.value
        assert figures["hover during the check"] < 1.0

        # version 3 supersedes version 2 mid-check: 2 is cancelled and never published
        changed = time.perf_counter()
        s.send_change(uri, broken)
        diagnostics = await s.next_diagnostics(uri, 1, timeout=SLOW)
        figures["change → diagnostics (superseding a running check)"] = s.published_at[uri][1] - changed
        assert [d.code for d in diagnostics] == ["E101"]
        assert [p.version for p in s.published[uri]] == [1, 3]
        # (how long the superseding check took is a figure, not an assertion: on a loaded 2-core
        # machine it ranged from 1.3x to 2x one check; the versions published are what must hold)
        await asyncio.sleep(1.0)
        assert [p.version for p in s.published[uri]] == [1, 3]

    session = run_lsp(scenario)
    assert session.returncode == 0
    print("\n20,000-line document: " + "; ".join(f"{k} {v * 1000:.0f} ms" for k, v in figures.items()))


def _hover(path, line, character):
    from lsprotocol import types

    return types.HoverParams(text_document=types.TextDocumentIdentifier(uri=uri_of(path)),
                             position=types.Position(line=line, character=character))


def test_typing_is_debounced_and_only_the_last_version_is_published(tmp_path):
    path = tmp_path / "small.spd"
    good = "operation grasp;\nrobot r { can grasp = 1 s; }\njob j { plan { grasp } }\n"

    async def scenario(s):
        uri = uri_of(path)
        assert await s.open(path, good) == []
        for i in range(10):  # ten keystrokes, faster than the debounce
            s.send_change(uri, good + "job k { plan { gr" + "a" * i + " } }\n")
            await asyncio.sleep(DEBOUNCE / 10)
        diagnostics = await s.next_diagnostics(uri, 1)
        assert [d.message.split("\n")[0] for d in diagnostics] == ["unknown operation `gr" + "a" * 9 + "`"]
        await asyncio.sleep(DEBOUNCE + 0.5)
        assert [p.version for p in s.published[uri]] == [1, 11]

    run_lsp(scenario)


@pytest.mark.parametrize("polite", [True, False], ids=["shutdown-exit", "stdin-closed"])
def test_the_server_exits_at_once_during_a_long_check(polite):
    from raw_lsp import RawServer, frame

    server = RawServer()
    try:
        server.initialize()
        doc = {"uri": "file:///big.spd", "languageId": "spd", "version": 1, "text": big_model(2858)}
        server.send(frame({"jsonrpc": "2.0", "method": "textDocument/didOpen", "params": {"textDocument": doc}}))
        time.sleep(1.0)  # the check runs (seconds for this model)
        start = time.perf_counter()
        code = server.shutdown() if polite else server.close()
        took = time.perf_counter() - start
    finally:
        if server.process.returncode is None:
            server.process.kill()
    assert code == (0 if polite else 1)
    assert took < 3.0, f"the exit waited {took:.1f} s for the check"
