"""The CP-SAT backend: the IR as a CpModel, solved, mapped back to a :class:`~spdl.scheduling.schedule.Schedule`.

A package of its own beside :mod:`spdl.gym` and :mod:`spdl.mdp` (not under :mod:`spdl.backends`, whose
registry would run first and, through the gym target, import this package back), in the manner of
PyJobShop's ``solvers/ortools/``:

* :mod:`~spdl.cpsat.variables` — the variables, the horizon and the hint;
* :mod:`~spdl.cpsat.constraints` — one method per rule of the shared semantics;
* :mod:`~spdl.cpsat.objective` — the criteria's expressions and their values from a schedule;
* :mod:`~spdl.cpsat.model` — :func:`compile_model`: refusals, warm start, variables, rules, objectives, hint;
* :mod:`~spdl.cpsat.driver` — the one solver driver (parameters, solution callback, progress, reading back),
  shared by :func:`solve`, :func:`explain` and the replanner (:mod:`spdl.execution.plan`);
* :mod:`~spdl.cpsat.search` — :func:`solve`: how the budget is spent (routes search beside CP-SAT, stages);
* :mod:`~spdl.cpsat.conflicts` — :func:`explain`: an infeasible model's conflicting declarations.

Encoding (docs/backends/cpsat.md has the full account):

* a job ``j`` has start ``S``, duration ``D`` and end ``E = S + D``; a boolean per
  plan, exactly one true; per (plan, operation, eligible robot) a boolean, exactly
  one robot per operation of the chosen plan, a robot at most once per plan; operations alike (the same
  operation and robots) share one boolean per robot, as many true as the group has operations;
* ``D`` is the maximum of the chosen operations' durations and the chosen plan's floor (the larger of the
  job's and the plan's ``duration``; ``add_max_equality``, or ``D = sum(floor_p * plan_p)`` where no plan has
  operations): all robots of a plan start together and are released together;
* renewable resources: a cumulative per resource of the job's ``uses`` over its interval, each plan's over an
  optional interval present iff the job runs it (fixed at the plan's length where it has no operations, as a
  mode of a multi-mode project) and each chosen ability's; stocks: the job's ``consumes`` and, under its
  literal, the plan's, taken at the start (one linear constraint without deliveries, else a cumulative);
* per robot an optional interval per job it may do, present iff it is assigned;
  no-overlap per robot, and where travel, setups or continuity matter a circuit over
  the robot's jobs (plus its start node) whose arcs carry ``S_next >= E_prev +
  changeover`` (travel, and a setup under the literals that select the operations it
  is between, by way of its tool station; none from the start node);
* precedence ``S_b >= E_a``; continuity (A -> B, op -> then): the robot doing ``op``
  in A does ``then`` in B and the circuit arc A -> B is taken (nothing in between);
* release times, deadlines and energy budgets, each deadline/budget/continuity
  guarded by an assumption literal so an infeasible model is explained by the
  declarations in conflict;
* a robot that may charge (:mod:`~spdl.cpsat.charging`): a few optional visits to chargers as nodes of its
  circuit, each an interval in its no-overlap and its charger's capacity, and a level per node (after a job
  ``L <= L_prev - travel - operation``, after a charge ``L <= arrival + rate * D`` and ``<= full``, all
  ``>= 0``); the first job's changeover has the setup from the robot's start ``tool``;
* the redundant load bound ``sum of assigned durations <= |robots| * makespan``;
* a warm start from the earliest-completion-time dispatcher hints every variable (a job shop's solve
  drops the hint: it slows the proof). The horizon is the warm start's makespan only for a makespan
  objective where a robot travels, the model has no resources and the warm start keeps every rule;
  otherwise (no robot travels, a rule broken, another criterion, no warm start) it is the safe sum: the
  latest fixed time a job may wait for (release, robot start, window opening, delivery, end of an
  unavailable period) plus the jobs' longest durations (plus, where robots travel, their longest travel):
  CP-SAT proves job shops faster in those wider domains.
"""

from spdl.cpsat.conflicts import explain
from spdl.cpsat.driver import Driver, solution_charges, solution_jobs
from spdl.cpsat.model import compile_model
from spdl.cpsat.objective import objective_value
from spdl.cpsat.options import Budget, Options, Progress
from spdl.cpsat.search import solve
from spdl.cpsat.variables import Compiled, Group, hint

__all__ = ["Budget", "Compiled", "Driver", "Group", "Options", "Progress", "compile_model", "explain", "hint",
           "objective_value", "solution_charges", "solution_jobs", "solve"]
