"""The precedence DAG as Graphviz DOT (``spdl graph``).

One node per job, labelled with its name, its kind and the operations of each
plan; one arc per precedence arc. An arc that is also a continuity arc is drawn
once, bold and blue, labelled with the continued operation(s). Continuity arcs
without a precedence arc (an E402 error) are drawn dashed and red. The output
depends only on the model: jobs in declaration order, arcs in the order written.
"""

from __future__ import annotations

from spdl import ir

CONTINUITY_STYLE = 'style=bold, color=blue, fontcolor=blue'
DANGLING_STYLE = 'style="bold,dashed", color=red, fontcolor=red'


def quote(text: str) -> str:
    """A DOT double-quoted string: any name (``strut[3]``, ``node``, ``a"b``) is a valid ID."""
    escaped = (text.replace("\\", "\\\\").replace('"', '\\"')
               .replace("\r\n", "\n").replace("\r", "\n").replace("\n", "\\n"))
    return f'"{escaped}"'


def _label(lines: list[str]) -> str:
    # each line is escaped on its own; they are joined with DOT's centred line break `\n`
    return quote("\n".join(lines))


def _kind(job: ir.Job) -> str:
    if job.kind == "move" and job.component:
        return f"move {job.component}"
    if job.kind == "affix" and job.joint:
        return f"affix {job.joint}"
    return job.kind


def _operation(op: ir.PlanOperation) -> str:
    if op.robots is None:
        return op.operation
    return f"{op.operation} by {' | '.join(op.robots)}"


def job_label(job: ir.Job) -> list[str]:
    lines = [job.name, f"({_kind(job)})"]
    for plan in job.plans:
        ops = ", ".join(_operation(op) for op in plan.operations)
        lines.append(f"{plan.name}: {ops}" if len(job.plans) > 1 or not _default_plan_name(plan.name) else ops)
    return lines


def _default_plan_name(name: str) -> bool:
    return name.startswith("p") and name[1:].isdigit()


def to_dot(model: ir.Model) -> str:
    name = model.name or "precedence"
    out = [
        f"digraph {quote(name)} {{",
        "    rankdir=LR;",
        '    node [shape=box, style=rounded, fontname="Helvetica"];',
        '    edge [fontname="Helvetica"];',
    ]
    for job in model.jobs:
        out.append(f"    {quote(job.name)} [label={_label(job_label(job))}];")

    continued: dict[tuple[str, str], list[str]] = {}
    for c in model.continuity:
        ops = continued.setdefault((c.source, c.target), [])
        if c.operation not in ops:
            ops.append(c.operation)

    arcs: list[tuple[str, str]] = []
    seen: set[tuple[str, str]] = set()
    for arc in model.precedence:
        key = (arc.source, arc.target)
        if key not in seen:
            seen.add(key)
            arcs.append(key)
    for source, target in arcs:
        line = f"    {quote(source)} -> {quote(target)}"
        carried = continued.get((source, target))
        if carried:
            line += f" [{CONTINUITY_STYLE}, label={quote(', '.join(carried))}]"
        out.append(line + ";")
    for (source, target), ops in continued.items():
        if (source, target) not in seen:
            out.append(f"    {quote(source)} -> {quote(target)} [{DANGLING_STYLE}, label={quote(', '.join(ops))}];")
    out.append("}")
    return "\n".join(out) + "\n"
