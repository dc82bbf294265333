"""Does a schedule belong to this model at all?

Checking a schedule made for another model lists a violation per job, which
buries the one thing worth saying: it is the wrong file. :func:`foreign_schedule`
says that first, from the names alone (jobs, robots, plans), before any checking.
"""

from __future__ import annotations

from spdl import ir
from spdl.scheduling.schedule import Schedule

#: how many unknown names a message shows
_SHOWN = 3


def foreign_schedule(model: ir.Model, schedule: Schedule) -> str | None:
    """Why ``schedule`` was evidently made for another model, or ``None`` when it may be this one's.

    Foreign means: more than half of its job names are unknown to the model, or
    none of its robots is known, or none of the plans of its known jobs exists.
    A schedule with a few wrong names is not foreign: the checker reports those.
    """
    if not schedule.jobs:
        return None
    model_name = f"model `{model.name}`" if model.name else "the model"
    jobs = {j.name: j for j in model.jobs}
    names = list(dict.fromkeys(e.job for e in schedule.jobs))
    unknown = [n for n in names if n not in jobs]
    if len(unknown) * 2 > len(names):
        return (f"the schedule does not belong to {model_name}: {_count(unknown, names, 'job')} "
                f"{'is' if len(unknown) == 1 else 'are'} not in it ({_some(unknown)})")
    robots = {r.name for r in model.robots}
    used = list(dict.fromkeys(r for e in schedule.jobs for r in e.robots.values()))
    if used and not any(r in robots for r in used):
        return f"the schedule does not belong to {model_name}: none of its robots is in it ({_some(used)})"
    plans = [(e.job, e.plan) for e in schedule.jobs if e.job in jobs]
    if plans and not any(plan in {p.name for p in jobs[job].plans} for job, plan in plans):
        return (f"the schedule does not belong to {model_name}: none of its jobs' plans is in it "
                f"({_some([f'{job}.{plan}' for job, plan in plans])})")
    return None


def _count(some: list[str], of: list[str], what: str) -> str:
    return f"{len(some)} of its {len(of)} {what}{'s' if len(of) != 1 else ''}"


def _some(names: list[str]) -> str:
    shown = ", ".join(f"`{n}`" for n in names[:_SHOWN])
    return shown + (f" and {len(names) - _SHOWN} more" if len(names) > _SHOWN else "")
