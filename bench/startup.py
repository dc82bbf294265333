"""How long the command line takes to start: the wall time of short commands, and where an import spends it.

    python bench/startup.py [--repeat 15]

Each command runs ``--repeat`` times in a fresh interpreter (the console script, as a user or an editor calls it);
the median and the fastest run are printed. Then ``python -X importtime`` of ``spdl check`` lists the modules
whose import (with what they import) costs the most. Machines here are noisy: compare medians of one run, and
read the fastest run as what an idle machine gives.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "block_and_post.spd"

#: what is timed, and the goal on an idle machine (seconds)
COMMANDS = {
    "spdl --version": (["--version"], 0.15),
    "spdl --help": (["--help"], None),
    "spdl check examples/block_and_post.spd": (["check", str(EXAMPLE)], 0.35),
}


def spdl_command() -> list[str]:
    script = Path(sys.executable).with_name("spdl")
    return [str(script)] if script.exists() else [shutil.which("spdl") or "spdl"]


def timed(argv: list[str], repeat: int) -> list[float]:
    seconds = []
    for _ in range(repeat):
        start = time.perf_counter()
        subprocess.run(spdl_command() + argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=False)
        seconds.append(time.perf_counter() - start)
    return seconds


def import_table(argv: list[str], top: int) -> list[tuple[int, str]]:
    """``(cumulative microseconds, module)`` of the costliest top-level imports of running ``spdl argv``."""
    code = f"import sys; from spdl.cli import main; sys.argv = ['spdl', *{argv!r}]; main(sys.argv[1:])"
    done = subprocess.run([sys.executable, "-X", "importtime", "-c", code], capture_output=True, text=True,
                          env={**os.environ, "PYTHONDONTWRITEBYTECODE": "1"}, check=False)
    rows = []
    for line in done.stderr.splitlines():
        if not line.startswith("import time:") or "cumulative" in line:
            continue
        _, self_us, cumulative, name = (part.strip() for part in line.replace("import time:", "|").split("|"))
        depth = (len(line.split("|")[2]) - len(line.split("|")[2].lstrip())) // 2
        if depth <= 1:  # a module imported by the command itself, not inside another's import
            rows.append((int(cumulative), name))
    return sorted(rows, reverse=True)[:top]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=15, help="runs of each command (default 15)")
    parser.add_argument("--top", type=int, default=12, help="rows of the import table (default 12)")
    args = parser.parse_args()
    timed(["--version"], 2)  # the bytecode cache and the disk cache, before the clock counts
    print(f"{'command':44} {'median s':>9} {'fastest s':>10} {'goal s':>7}")
    for name, (argv, goal) in COMMANDS.items():
        seconds = timed(argv, args.repeat)
        goal_text = f"{goal:.2f}" if goal is not None else "-"
        print(f"{name:44} {statistics.median(seconds):9.3f} {min(seconds):10.3f} {goal_text:>7}")
    print(f"\npython -X importtime, `spdl check {EXAMPLE.relative_to(ROOT)}`: the costliest imports (cumulative)")
    for micros, module in import_table(["check", str(EXAMPLE)], args.top):
        print(f"  {micros / 1000:8.1f} ms  {module}")


if __name__ == "__main__":
    main()
