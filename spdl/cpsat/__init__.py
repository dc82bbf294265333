"""The CP-SAT backend: the IR as a CpModel, solved, mapped back to a :class:`~spdl.scheduling.schedule.Schedule`.

A package of its own beside :mod:`spdl.gym` and :mod:`spdl.mdp` (not under :mod:`spdl.backends`, whose
registry would run first and, through the gym target, import this package back). What callers use:
:func:`solve`, :func:`explain`, :func:`compile_model`, :class:`Options`, :class:`Budget`, :class:`Progress`.
"""

from spdl.cpsat.solver import (
    Budget,
    Compiled,
    Group,
    Options,
    Progress,
    compile_model,
    explain,
    hint,
    objective_value,
    solution_jobs,
    solve,
)

__all__ = ["Budget", "Compiled", "Group", "Options", "Progress", "compile_model", "explain", "hint",
           "objective_value", "solution_jobs", "solve"]
