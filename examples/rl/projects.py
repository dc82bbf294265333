"""The experiment's test projects: a version-independent generator (docs/experiments.md).

Test project ``s`` (``s = 0 .. 99``) of ``examples/paper_rl.spd``'s scenario is 50
jobs drawn from SplitMix64 seeded with ``s`` — plain 64-bit integer arithmetic,
the same in every Python and NumPy version (NumPy's ``Generator`` methods may change
their streams between releases; this may not):

    state = s
    next():  state = (state + 0x9E3779B97F4A7C15) mod 2^64
             z = state
             z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) mod 2^64
             z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) mod 2^64
             return z ^ (z >> 31)

For job ``i = 0 .. 49``, in order, three draws: its template
``next() % 3`` (0 manipulation, 1 alignment, 2 locomotion: the scenario's equal
mix), its cell ``x = next() % 20`` and ``y = next() % 20``. (The modulo bias is
below 2^-59.) Job ``i`` is named ``job[i]`` and arrives ``i``-th, as in a sampled
project. ``test_projects.json`` beside this file lists the 100 projects; a test
checks the generator against it.

Training projects are the env's own samples (``reset(options={"project_seed": s})``,
NumPy) with ``s >= 1000``: a different generator, so the sets are disjoint by
construction; they need not be version-independent.
"""

from __future__ import annotations

from spdl import ir

MASK64 = (1 << 64) - 1
TEMPLATES = ("manipulation", "alignment", "locomotion")
JOBS, WIDTH, HEIGHT = 50, 20, 20


def splitmix64(seed: int):
    state = seed & MASK64
    while True:
        state = (state + 0x9E3779B97F4A7C15) & MASK64
        z = state
        z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & MASK64
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & MASK64
        yield z ^ (z >> 31)


def project_jobs(seed: int) -> list[tuple[str, int, int]]:
    """Test project ``seed``: (template, x, y) per job, in arrival order."""
    draw = splitmix64(seed)
    out = []
    for _ in range(JOBS):
        t = next(draw) % 3
        x = next(draw) % WIDTH
        y = next(draw) % HEIGHT
        out.append((TEMPLATES[t], int(x), int(y)))
    return out


def make_project(model: ir.Model, seed: int, travel: bool = True) -> ir.Model:
    """Test project ``seed`` as a model (the scenario's robots, its jobs; as ``sample_project`` builds one)."""
    templates = {t.name: t for t in model.templates}
    jobs = []
    for i, (name, x, y) in enumerate(project_jobs(seed)):
        template = templates[name]
        location = ir.Location(coords=(float(x), float(y)))
        jobs.append(ir.Job(name=f"job[{i}]", kind="task", start=location, end=location,
                           plans=[p.model_copy(deep=True) for p in template.plans], robots=template.robots,
                           type=template.type or template.name, weight=template.weight))
    project = model.model_copy(deep=True)
    project.jobs = jobs
    project.precedence, project.continuity = [], []
    if not travel:
        for robot in project.robots:
            robot.speed = None
    return project


def parse_range(text: str) -> list[int]:
    """``"0..99"`` (inclusive), ``"3"``, ``"0,5,7"`` or ``"0..4,10"``."""
    out: list[int] = []
    for part in text.split(","):
        part = part.strip()
        if ".." in part:
            a, b = part.split("..", 1)
            out.extend(range(int(a), int(b) + 1))
        elif part:
            out.append(int(part))
    return out


if __name__ == "__main__":  # regenerate test_projects.json
    import json
    from pathlib import Path

    data = {str(s): [list(j) for j in project_jobs(s)] for s in range(100)}
    (Path(__file__).with_name("test_projects.json")).write_text(json.dumps(data, separators=(",", ":")) + "\n")
