"""One executor for all parallel work: episodes of ``spdl execute``, design points of ``spdl sweep``,
the benchmarks.

Work is a list of *items*, each with an index; a *factory* (a module-level function, so it pickles)
turns a *context* (the model, the options, an initial plan: anything picklable) into a worker, a
callable run on one item. The context is shipped once per process and the worker built once per
process (cached by the run's key), so a policy's set-up — a solved MDP, a simulator — is not redone
per episode.

* ``workers=1``: in this process, one item after the other (no pool).
* ``workers=K``: a local process pool of ``K`` processes (``spawn``: no inherited solver threads).
* ``ray=ADDRESS``: Ray tasks (``pip install 'spdl[ray]'``): ``"local"`` starts a Ray on this machine
  with ``workers`` CPUs, ``"auto"`` joins the cluster this machine belongs to (``ray start``), any
  other string is a cluster address (``ray://head:10001``); an already initialised Ray is used as is.

Results do not depend on the executor: every item's randomness comes from its own seed
(:func:`item_seed`, from the run seed and the item's index), results are returned in index order,
and a failing item (an exception) becomes an :class:`Outcome` carrying the error and its traceback;
the other items still run.
"""

from __future__ import annotations

import math
import os
import traceback
import uuid
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from typing import Any

import numpy as np

#: chunks per worker: small enough to balance, large enough to amortise a task's overhead
CHUNKS_PER_WORKER = 4
MAX_CHUNK = 64


def item_seed(seed: int, index: int) -> int:
    """The seed of item ``index`` of a run with ``seed``: independent of order, executor and workers."""
    sequence = np.random.SeedSequence(entropy=int(seed) % 2**63, spawn_key=(int(index),))
    return int(sequence.generate_state(1, np.uint64)[0] >> np.uint64(1))


@dataclass
class Outcome:
    """One item's result, or the error it raised."""

    index: int
    value: Any = None
    error: str | None = None
    traceback: str | None = None

    @property
    def ok(self) -> bool:
        return self.error is None


# ------------------------------------------------------------------ the worker side
_WORKERS: dict[str, Callable[[Any], Any]] = {}
_PROCESS: dict[str, tuple[Callable[[Any], Callable[[Any], Any]], Any]] = {}


def _worker(key: str, factory: Callable[[Any], Callable[[Any], Any]], context: Any) -> Callable[[Any], Any]:
    found = _WORKERS.get(key)
    if found is None:
        if len(_WORKERS) > 8:
            _WORKERS.clear()
        found = _WORKERS[key] = factory(context)
    return found


def _run_items(key: str, factory, context, items: Sequence[tuple[int, Any]]) -> list[Outcome]:
    worker = _worker(key, factory, context)
    out = []
    for index, item in items:
        try:
            out.append(Outcome(index, worker(item)))
        except Exception as failure:  # one failing item never loses the others
            out.append(Outcome(index, None, f"{type(failure).__name__}: {failure}", traceback.format_exc()))
    return out


def _init_process(key: str, factory, context) -> None:
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    _PROCESS[key] = (factory, context)


def _run_in_process(key: str, items: Sequence[tuple[int, Any]]) -> list[Outcome]:
    factory, context = _PROCESS[key]
    return _run_items(key, factory, context, items)


# ------------------------------------------------------------------ the driver
def chunks(items: Sequence[tuple[int, Any]], workers: int) -> list[list[tuple[int, Any]]]:
    size = max(1, min(MAX_CHUNK, math.ceil(len(items) / max(1, workers * CHUNKS_PER_WORKER))))
    return [list(items[i:i + size]) for i in range(0, len(items), size)]


def run(factory: Callable[[Any], Callable[[Any], Any]], context: Any, items: Sequence[Any], *, workers: int = 1,
        ray: str | None = None, progress: Callable[[int], None] | None = None) -> list[Outcome]:
    """``factory(context)(item)`` for every item, in index order (see the module docstring)."""
    indexed = list(enumerate(items))
    key = uuid.uuid4().hex
    if workers < 1:
        raise ValueError("workers must be at least 1")
    if ray is not None:
        outcomes = _run_ray(key, factory, context, indexed, workers, ray, progress)
    elif workers == 1 or len(indexed) <= 1:
        outcomes = []
        for chunk in chunks(indexed, 1):
            outcomes += _run_items(key, factory, context, chunk)
            if progress:
                progress(len(chunk))
        _WORKERS.pop(key, None)
    else:
        outcomes = _run_pool(key, factory, context, indexed, workers, progress)
    return sorted(outcomes, key=lambda o: o.index)


#: why a pool whose processes die before any work is done usually does (``spawn`` re-imports the caller's script)
POOL_START_FAILED = ("the worker processes stopped before any item finished. A script that runs episodes on "
                     "several workers must start them under `if __name__ == \"__main__\":` (each worker "
                     "re-imports the script); a worker killed by the system (memory) stops them too. "
                     "Otherwise run with workers=1 to see the error")


class PoolStartError(RuntimeError):
    """The local pool broke before any item finished: nothing ran, so there is no per-item result to give."""


def _run_pool(key, factory, context, indexed, workers: int, progress) -> list[Outcome]:
    import multiprocessing
    from concurrent.futures.process import BrokenProcessPool

    parts = chunks(indexed, workers)
    out: list[Outcome] = []
    with ProcessPoolExecutor(max_workers=min(workers, len(parts)), mp_context=multiprocessing.get_context("spawn"),
                             initializer=_init_process, initargs=(key, factory, context)) as pool:
        pending = {pool.submit(_run_in_process, key, part): part for part in parts}
        while pending:
            finished, _ = wait(pending, return_when=FIRST_COMPLETED)
            for future in finished:
                part = pending.pop(future)
                try:
                    got = future.result()
                except BrokenProcessPool as failure:
                    if not out:  # nothing finished: most often the processes could not start
                        pool.shutdown(wait=False, cancel_futures=True)
                        raise PoolStartError(POOL_START_FAILED) from failure
                    got = [Outcome(i, None, f"{type(failure).__name__}: {failure}", traceback.format_exc())
                           for i, _ in part]
                except Exception as failure:  # the process died: every item of its chunk is reported
                    got = [Outcome(i, None, f"{type(failure).__name__}: {failure}", traceback.format_exc())
                           for i, _ in part]
                out += got
                if progress:
                    progress(len(part))
    return out


class RayUnavailable(RuntimeError):
    """Ray cannot be used: not installed (the ``[ray]`` extra), or no cluster at the address; the message
    says what to do (the command line prints it as an error, exit 1)."""


NOT_INSTALLED = ("Ray is not installed: it comes with the optional extra [ray] (pip install 'spdl[ray]'); "
                 "or run without --ray (-j/--workers K uses local processes)")


def no_cluster(address: str, failure: BaseException) -> str:
    """What to do when ``ray.init(address=...)`` finds no cluster."""
    where = "on this machine or in RAY_ADDRESS" if address == "auto" else f"at {address}"
    return (f"no running Ray cluster found {where} ({type(failure).__name__}: {str(failure).splitlines()[0][:200]}); "
            "start one with `ray start --head` (then --ray auto), give its address (--ray HOST:6379 or "
            "ray://HOST:10001), or use --ray local to start a Ray for this run only")


def connect_ray(address: str, workers: int):
    """Ray, initialised for ``address`` (``local``, ``auto`` or a cluster address) unless it already is;
    :class:`RayUnavailable` when Ray is missing or finds no cluster."""
    try:
        import ray
    except ImportError:
        raise RayUnavailable(NOT_INSTALLED) from None
    if not ray.is_initialized():
        if address == "local":
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
        else:
            try:
                ray.init(address=address, log_to_driver=False)
            except ConnectionError as failure:  # "Could not find any running Ray instance", a refused address
                raise RayUnavailable(no_cluster(address, failure)) from None
    return ray


def _run_ray(key, factory, context, indexed, workers: int, address: str, progress) -> list[Outcome]:
    ray = connect_ray(address, workers)
    remote = ray.remote(num_cpus=1)(_run_items)
    shared = ray.put(context)
    cpus = int(ray.cluster_resources().get("CPU", workers)) or workers
    pending = {remote.remote(key, factory, shared, part): part for part in chunks(indexed, max(workers, cpus))}
    out: list[Outcome] = []
    while pending:
        done, _ = ray.wait(list(pending), num_returns=1)
        for ref in done:
            part = pending.pop(ref)
            try:
                got = ray.get(ref)
            except Exception as failure:
                got = [Outcome(i, None, f"{type(failure).__name__}: {failure}", traceback.format_exc()) for i, _ in part]
            out += got
            if progress:
                progress(len(part))
    return out
