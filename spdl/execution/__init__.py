"""Execution under uncertainty, design sweeps and the one executor (:mod:`.execute`, :mod:`.sweep`,
:mod:`.executor`). The limits live here, importable without numpy, so the command line checks them
before any work."""

#: episodes one run may have in all (episodes x policies): each is kept (its makespan and statistics) and
#: its seed drawn up front; a million is far more than a 95 % interval needs (it narrows as 1/sqrt(n))
MAX_EPISODES = 1_000_000

#: the largest planning budget (deterministic seconds: ``--plan-time``, ``--replan-time``, ``sweep --time-limit``):
#: the initial plan's routes search runs a fixed number of steps per second of it, so a budget of 1e300 would
#: never end even on a model solved at once
MAX_BUDGET = 86_400.0
