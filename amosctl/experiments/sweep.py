"""One executor for every multi-run experiment: cells in, results out in cell order, wherever they ran.

A :class:`Cell` is plain, picklable data: an experiment name, parameters (a sorted tuple of name/value
pairs) and a seed. A **cell function** ``fn(cell, workdir) -> dict`` turns one cell into a JSON-able
result (a dict of numbers); it is named by ``module:qualname`` so a worker process or a Ray worker
imports it, and it must depend on nothing but the cell (the same cell gives the same numbers serially,
on the pool and on Ray: ``tests/experiments/test_sweep.py`` checks it with real simulator cells).
``workdir`` is a folder of the cell's own for its files (a run's log): a fresh temporary folder removed
afterwards, or, with ``workdir=`` given to :func:`run_sweep`, a kept folder under it; it is never part of
the cell's key.

:func:`run_sweep` runs the cells with one of three executors:

* ``serial``: one after another in this process;
* ``pool``: a local :class:`~concurrent.futures.ProcessPoolExecutor` of ``workers`` processes (default
  ``os.cpu_count()``), started by ``forkserver`` (docs/sweeps.md#start-method: never ``fork``, the
  parent may hold MuJoCo, BLAS or log-writer threads); each cell builds its own simulator in the
  worker (building one is ~12 ms against ~190 ms for a 5 s walk, and nothing carries over between cells);
* ``ray``: ``ray.remote`` tasks with ``num_cpus=1`` on a local Ray instance or a cluster
  (``ray_address``); Ray is imported only here (``pip install 'amosctl[cluster]'``).

Finished cells go to a :class:`~amosctl.experiments.cache.Cache` (when ``cache=`` is given) as they
arrive, so a sweep interrupted by Ctrl-C or a failure resumes where it stopped; ``fresh=True`` runs every
cell again (and stores the new results). Progress goes to ``on_progress`` (cells done / total, elapsed,
an estimate of the rest). A cell whose function raises is reported by :class:`SweepFailed` with the cell
and the message (``ValueError: ... (at file.py:12 in fn)``), not with a traceback of the pool (a worker
that dies fails the cells it left unfinished, as ``BrokenProcessPool``). Ctrl-C
cancels the cells not started, lets the running ones finish (and stores them), shuts the pool down and
raises :class:`SweepInterrupted`; a second Ctrl-C stops the workers at once.
"""

from __future__ import annotations

import contextlib
import dataclasses
import importlib
import math
import os
import re
import shutil
import signal
import sys
import tempfile
import time
import traceback
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from amosctl.errors import AmosError
from amosctl.experiments.cache import Cache, canonical_json, cell_key, code_version

ParamValue = str | int | float | bool | None
"""A parameter's value: JSON's scalars (a float must be finite)."""
CellFn = Callable[["Cell", Path], Mapping[str, Any]]
"""A cell function: the cell and its working folder -> a JSON-able result."""
Executor = Literal["serial", "pool", "ray"]
EXECUTORS: tuple[str, ...] = ("serial", "pool", "ray")
StartMethod = Literal["forkserver", "spawn"]
DEFAULT_START_METHOD: StartMethod = "forkserver"
"""docs/sweeps.md#start-method: forkserver starts a pool's workers faster than spawn and, unlike fork,
never copies the parent's threads."""
MAX_RESULT_BYTES = 64 * 1024
"""The largest result (as JSON) a cell may return; results are kept in memory and in the cache."""
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")
_PARAM = re.compile(r"^[A-Za-z_][A-Za-z0-9_.-]{0,63}$")


# ------------------------------------------------------------------------------------------------ cells


@dataclass(frozen=True, slots=True)
class Cell:
    """One point of a sweep: plain data that pickles to any worker and names its cached result.

    Build one with :meth:`of` (parameters from a mapping, sorted here); the experiment name is also a
    folder name in the cache (letters, digits, ``_ . -``).
    """

    experiment: str
    params: tuple[tuple[str, ParamValue], ...]
    seed: int = 0

    def __post_init__(self) -> None:
        if not _NAME.match(self.experiment):
            raise ValueError(f"experiment name {self.experiment!r}: letters, digits and _ . - (at most 64)")
        names = [name for name, _ in self.params]
        if names != sorted(set(names)):
            raise ValueError(f"cell parameters must be sorted and unique, got {names}")
        for name, value in self.params:
            if not _PARAM.match(name):
                raise ValueError(f"parameter name {name!r}: a letter or _ then letters, digits, _ . -")
            if value is not None and not isinstance(value, str | int | float | bool):
                raise ValueError(f"parameter {name}={value!r}: a str, int, float, bool or None")
            if isinstance(value, float) and not math.isfinite(value):
                raise ValueError(f"parameter {name}={value!r}: a float must be finite (JSON has no NaN)")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f"seed {self.seed!r}: an integer >= 0")

    @classmethod
    def of(cls, experiment: str, params: Mapping[str, ParamValue] | None = None, seed: int = 0) -> Cell:
        """A cell from a parameter mapping (any order)."""
        return cls(experiment, tuple(sorted((params or {}).items())), seed)

    @property
    def param_dict(self) -> dict[str, ParamValue]:
        """The parameters as a dict."""
        return dict(self.params)

    def get(self, name: str, default: ParamValue = None) -> ParamValue:
        """One parameter's value, or ``default``."""
        return self.param_dict.get(name, default)

    def label(self) -> str:
        """``flat-walk mi=0.19 seed=1``: how messages name the cell."""
        params = " ".join(f"{k}={v}" for k, v in self.params)
        return f"{self.experiment} {params + ' ' if params else ''}seed={self.seed}"


def fn_ref(fn: str | CellFn) -> str:
    """``module:qualname`` of a cell function (given as a function or as that string already); a lambda
    or a function defined inside another cannot be imported by a worker and is refused."""
    if isinstance(fn, str):
        if ":" not in fn:
            raise ValueError(f"a cell function is named 'module:function', got {fn!r}")
        return fn
    module, qualname = getattr(fn, "__module__", None), getattr(fn, "__qualname__", "")
    if not module or "<" in qualname:
        raise ValueError(f"{fn!r} is not importable by a worker: define the cell function at module level")
    return f"{module}:{qualname}"


def preload_of(ref: str) -> tuple[str, ...]:
    """The modules a cell function's module names in ``SWEEP_PRELOAD`` (the heavy imports of its first
    call), which a forkserver pool imports once before it forks the workers; () when it names none."""
    module = sys.modules.get(ref.partition(":")[0])
    names = getattr(module, "SWEEP_PRELOAD", ())
    return tuple(n for n in names if isinstance(n, str))


def resolve_fn(ref: str) -> CellFn:
    """The cell function ``module:qualname`` names (imported here, in whichever process runs cells)."""
    module_name, _, qualname = ref.partition(":")
    module = sys.modules.get(module_name) or importlib.import_module(module_name)
    target: Any = module
    for part in qualname.split("."):
        target = getattr(target, part)
    if not callable(target):
        raise TypeError(f"{ref} is not callable")
    return target


# ----------------------------------------------------------------------------------- results and errors


@dataclass(frozen=True, slots=True)
class CellFailure:
    """A cell whose function raised: the cell and what was raised, as text."""

    cell: Cell
    error_type: str
    message: str
    where: str
    """``file.py:12 in fn``: the innermost frame of the cell function's traceback ("" if unknown)."""

    def __str__(self) -> str:
        where = f" (at {self.where})" if self.where else ""
        return f"{self.cell.label()}: {self.error_type}: {self.message}{where}"


class SweepFailed(AmosError):
    """Some cells failed (exit code 1). ``failures`` names them; ``results`` holds every result that
    did finish (None where a cell failed or did not run); finished cells are already in the cache."""

    def __init__(self, failures: Sequence[CellFailure], results: list[dict[str, Any] | None]) -> None:
        shown = "; ".join(str(f) for f in failures[:5])
        more = f"; and {len(failures) - 5} more" if len(failures) > 5 else ""
        super().__init__(f"{len(failures)} of {len(results)} cells failed: {shown}{more}")
        self.failures = list(failures)
        self.results = results


class SweepInterrupted(KeyboardInterrupt):
    """Ctrl-C stopped the sweep after the running cells finished (or at once, on a second Ctrl-C).
    ``results`` holds what finished (None elsewhere), already in the cache: run again to resume."""

    def __init__(self, results: list[dict[str, Any] | None]) -> None:
        self.results = results
        self.done = sum(r is not None for r in results)
        super().__init__(f"sweep interrupted: {self.done} of {len(results)} cells done; run again to resume")


@dataclass(frozen=True, slots=True)
class SweepProgress:
    """What :func:`run_sweep` tells ``on_progress`` after each cell (and once per cache hit)."""

    done: int
    """Cells finished, from the cache or run (failed ones included)."""
    total: int
    ran: int
    """Cells run in this sweep (not from the cache)."""
    cached: int
    failed: int
    elapsed_s: float
    eta_s: float | None
    """Estimated time for the cells still to run (from the rate of those run so far; None before one)."""
    cell: Cell
    source: Literal["cache", "ran", "failed"]


ProgressFn = Callable[[SweepProgress], None]


@dataclass(frozen=True, slots=True)
class SweepResult:
    """A finished sweep: one result per cell, in cell order, and where they came from."""

    results: list[dict[str, Any]]
    ran: int
    cached: int
    wall_s: float
    executor: str
    workers: int
    code: str
    """The code version the results belong to (:func:`~amosctl.experiments.cache.code_version`)."""
    cell_s: list[float | None] = dataclasses.field(default_factory=list)
    """Wall-clock seconds each cell took where it ran (None: from the cache), in cell order."""


# ------------------------------------------------------------------------------------- the worker side


@dataclass(frozen=True, slots=True)
class _Outcome:
    """What a worker sends back for one cell: a result, a failure or an interruption."""

    status: Literal["ok", "error", "interrupted"]
    result: dict[str, Any] | None = None
    error_type: str = ""
    message: str = ""
    where: str = ""
    elapsed_s: float = 0.0


def _where(exc: BaseException) -> str:
    frames = traceback.extract_tb(exc.__traceback__)
    if not frames:
        return ""
    last = frames[-1]
    return f"{Path(last.filename).name}:{last.lineno} in {last.name}"


def _normalise(result: object) -> dict[str, Any]:
    """The result as JSON gives it back (tuples become lists, keys strings), so a result read from the
    cache equals one just computed; raises ValueError for anything that is not a small JSON object."""
    import json

    if not isinstance(result, Mapping):
        raise ValueError(f"a cell function returns a dict, got {type(result).__name__}")
    try:
        text = json.dumps(dict(result), sort_keys=True, allow_nan=False)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"the result is not JSON (numbers must be finite; use None): {exc}") from None
    if len(text) > MAX_RESULT_BYTES:
        raise ValueError(f"the result is {len(text)} bytes of JSON; at most {MAX_RESULT_BYTES}")
    return json.loads(text)


def execute_cell(ref: str, cell: Cell, workdir: str | None) -> _Outcome:
    """Run one cell where this is called (this process, a pool worker, a Ray worker) and never raise:
    the outcome carries the result, or the exception as text (no traceback object crosses processes).

    ``workdir`` None: a temporary folder, removed afterwards; else that folder (created, kept)."""
    start = time.perf_counter()
    scratch: str | None = None
    try:
        if workdir is None:
            scratch = tempfile.mkdtemp(prefix="amosctl-cell-")
            folder = Path(scratch)
        else:
            folder = Path(workdir)
            folder.mkdir(parents=True, exist_ok=True)
        result = _normalise(resolve_fn(ref)(cell, folder))
        return _Outcome("ok", result, elapsed_s=time.perf_counter() - start)
    except KeyboardInterrupt:
        return _Outcome("interrupted", elapsed_s=time.perf_counter() - start)
    except Exception as exc:  # noqa: BLE001 - any failure of the cell is reported with its cell
        return _Outcome("error", None, type(exc).__name__, str(exc), _where(exc), time.perf_counter() - start)
    finally:
        if scratch is not None:
            shutil.rmtree(scratch, ignore_errors=True)
        if _in_worker:
            # A cell (amosctl.app.run's loop) may install its own SIGINT handler and restore the default
            # one; an idle worker must keep ignoring Ctrl-C, which the parent alone handles.
            signal.signal(signal.SIGINT, signal.SIG_IGN)


_in_worker = False


def _init_worker() -> None:
    """A pool worker ignores Ctrl-C (the terminal sends it to the whole process group): the parent
    decides what an interrupt does, and a worker killed while idle would break the pool."""
    global _in_worker
    _in_worker = True
    signal.signal(signal.SIGINT, signal.SIG_IGN)


# ------------------------------------------------------------------------------------- the parent side


@dataclass(slots=True)
class _Plan:
    """The cells of one sweep, deduplicated by key, with what the cache already had."""

    cells: list[Cell]
    keys: list[str]
    identities: dict[str, dict[str, Any]]
    results: dict[str, dict[str, Any]] = dataclasses.field(default_factory=dict)
    elapsed: dict[str, float] = dataclasses.field(default_factory=dict)
    failures: dict[str, CellFailure] = dataclasses.field(default_factory=dict)

    def ordered(self) -> list[dict[str, Any] | None]:
        return [self.results.get(k) for k in self.keys]


def _workdir_for(root: Path | None, cell: Cell, key: str) -> str | None:
    """``<root>/<experiment>/<params>-seed<n>-<key[:8]>``: readable, unique, not part of the key."""
    if root is None:
        return None
    slug = "-".join(f"{k}={v}" for k, v in cell.params) + ("-" if cell.params else "") + f"seed{cell.seed}"
    slug = re.sub(r"[^A-Za-z0-9_.=-]", "_", slug)[:80]
    return str(root / cell.experiment / f"{slug}-{key[:8]}")


def run_sweep(
    fn: str | CellFn,
    cells: Iterable[Cell],
    *,
    executor: Executor = "serial",
    workers: int | None = None,
    start_method: StartMethod = DEFAULT_START_METHOD,
    ray_address: str | None = None,
    cache: str | Path | Cache | None = None,
    fresh: bool = False,
    workdir: str | Path | None = None,
    stop_on_error: bool = True,
    on_progress: ProgressFn | None = None,
) -> SweepResult:
    """Run ``fn`` on every cell and return the results in cell order.

    ``executor``: ``serial``, ``pool`` (``workers`` processes, default the CPU count, started by
    ``start_method``) or ``ray`` (``ray_address``: ``"local"`` or None starts a Ray instance of
    ``workers`` CPUs for this sweep unless one is already initialised in this process, ``"auto"`` or
    ``host:port`` joins a running cluster). ``cache``: a folder (or a :class:`Cache`) for finished cells;
    None keeps nothing. ``fresh``: ignore cached results (new ones are still stored). ``workdir``: keep
    each cell's files under this folder (default: a temporary folder per cell, removed).
    ``stop_on_error``: on the first failing cell, start no more cells (the running ones finish and are
    kept); False runs every cell first. Either way failures raise :class:`SweepFailed` at the end.
    Ctrl-C raises :class:`SweepInterrupted` (see the module docstring).
    """
    if executor not in EXECUTORS:
        raise ValueError(f"executor {executor!r}: one of {', '.join(EXECUTORS)}")
    if workers is not None and workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if start_method not in ("forkserver", "spawn"):
        raise ValueError(f"start method {start_method!r}: forkserver or spawn (fork copies threads)")
    ref = fn_ref(fn)
    resolve_fn(ref)  # a missing module or function fails here, before any worker starts
    code = code_version(ref.partition(":")[0])
    store = cache if isinstance(cache, Cache) or cache is None else Cache(cache, code=code)
    if store is not None and store.code != code:
        raise ValueError(f"the cache is for code version {store.code}, these cells are {code}")
    root = Path(workdir).expanduser().resolve() if workdir is not None else None

    cell_list = list(cells)
    plan = _Plan(cell_list, [], {})
    for cell in cell_list:
        identity = {
            "experiment": cell.experiment,
            "params": dict(cell.params),
            "seed": cell.seed,
            "fn": ref,
            "code": code,
        }
        key = cell_key(identity)
        plan.keys.append(key)
        plan.identities.setdefault(key, identity)
    unique = dict(zip(plan.keys, cell_list, strict=True))

    t0 = time.perf_counter()
    total = len(cell_list)
    counts = {"done": 0, "ran": 0, "cached": 0, "failed": 0}
    run_start = [0.0]  # when the first cell was started (after the cache was read)
    copies = {key: plan.keys.count(key) for key in unique}

    def report(cell: Cell, key: str, source: Literal["cache", "ran", "failed"]) -> None:
        n = copies[key]
        counts["done"] += n
        counts[{"cache": "cached", "ran": "ran", "failed": "failed"}[source]] += n
        if on_progress is None:
            return
        elapsed = time.perf_counter() - t0
        run_elapsed = elapsed - run_start[0]
        computed = counts["ran"] + counts["failed"]
        remaining = total - counts["done"]
        eta = run_elapsed / computed * remaining if computed else None
        on_progress(SweepProgress(counts["done"], total, counts["ran"], counts["cached"], counts["failed"],
                                  elapsed, eta, cell, source))  # fmt: skip

    todo: list[tuple[str, Cell]] = []
    for key, cell in unique.items():
        hit = None if (store is None or fresh) else store.get(cell.experiment, key, plan.identities[key])
        if hit is not None:
            plan.results[key] = hit
            report(cell, key, "cache")
        else:
            todo.append((key, cell))
    run_start[0] = time.perf_counter() - t0

    def finished(key: str, outcome: _Outcome) -> bool:
        """Take one outcome; True when the sweep should start no more cells."""
        cell = unique[key]
        if outcome.status == "ok":
            assert outcome.result is not None
            plan.results[key] = outcome.result
            plan.elapsed[key] = outcome.elapsed_s
            if store is not None:
                try:
                    store.put(cell.experiment, key, plan.identities[key], outcome.result, outcome.elapsed_s)
                except (OSError, AmosError) as exc:
                    import warnings

                    warnings.warn(f"sweep cache: {cell.label()} not stored: {exc}", stacklevel=2)
            report(cell, key, "ran")
            return False
        if outcome.status == "interrupted":
            raise KeyboardInterrupt
        plan.failures[key] = CellFailure(cell, outcome.error_type, outcome.message, outcome.where)
        report(cell, key, "failed")
        return stop_on_error

    n_workers = 1
    jobs = [(key, cell, _workdir_for(root, cell, key)) for key, cell in todo]
    try:
        if executor == "serial" or not jobs:
            for key, cell, wd in jobs:
                if finished(key, execute_cell(ref, cell, wd)):
                    break
        elif executor == "pool":
            n_workers = min(workers or os.cpu_count() or 1, len(jobs))
            _run_pool(ref, jobs, n_workers, start_method, finished)
        else:
            n_workers = _run_ray(ref, jobs, workers, ray_address, finished)
    except KeyboardInterrupt:
        raise SweepInterrupted(plan.ordered()) from None
    if plan.failures:
        ordered_failures = [plan.failures[k] for k in unique if k in plan.failures]
        raise SweepFailed(ordered_failures, plan.ordered())
    results = plan.ordered()
    assert all(r is not None for r in results)
    return SweepResult(
        [r for r in results if r is not None],
        counts["ran"],
        counts["cached"],
        time.perf_counter() - t0,
        executor,
        n_workers,
        code,
        [plan.elapsed.get(k) for k in plan.keys],
    )


Finished = Callable[[str, _Outcome], bool]
Job = tuple[str, Cell, "str | None"]


@contextlib.contextmanager
def _ctrl_c_after() -> Iterator[None]:
    """Hold a Ctrl-C (SIGINT) that arrives inside the block until the block is done: a
    KeyboardInterrupt raised between storing a finished cell and reporting it would keep a result that
    was never reported. Only on the main thread, where Python delivers signals."""
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})


def _run_pool(ref: str, jobs: list[Job], n_workers: int, start_method: str, finished: Finished) -> None:
    """The jobs on a process pool. All are submitted at once (the pool feeds its workers one cell
    ahead), so cancelling the futures cancels every cell not started."""
    import multiprocessing

    context = multiprocessing.get_context(start_method)
    if start_method == "forkserver":
        # The fork server (one per parent process, started by the first pool) imports these once and
        # forks every worker from itself; without them each worker imports MuJoCo and the app itself.
        # Too late once the server runs: then the workers import as they go (slower, same results).
        context.set_forkserver_preload(["__main__", *preload_of(ref)])
    pool = ProcessPoolExecutor(max_workers=n_workers, mp_context=context, initializer=_init_worker)
    futures: dict[Future[_Outcome], str] = {}
    taken: set[Future[_Outcome]] = set()
    clean = False
    try:
        futures = {pool.submit(execute_cell, ref, cell, wd): key for key, cell, wd in jobs}
        pending = set(futures)
        stop = False
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for future in done:
                with _ctrl_c_after():  # a cell is stored and reported whole, or not taken at all
                    taken.add(future)
                    if future.cancelled():
                        continue
                    outcome = _pool_outcome(future)
                    if stop and outcome.status == "interrupted":
                        continue
                    if finished(futures[future], outcome) and not stop:
                        stop = True
                        for other in pending:
                            other.cancel()
        clean = True
    except KeyboardInterrupt:
        # First Ctrl-C: cancel what has not started, let the running cells finish and keep them.
        for future in futures:
            future.cancel()
        try:
            for future in futures:
                if future.cancelled() or future in taken:
                    continue
                outcome = future.result()
                if outcome.status == "ok":
                    finished(futures[future], outcome)
        except KeyboardInterrupt:
            _terminate(pool)  # a second Ctrl-C: stop the workers now
        except Exception:  # noqa: BLE001 - a broken pool while shutting down loses only running cells
            pass
        raise
    finally:
        if not clean:
            for future in futures:
                future.cancel()
        pool.shutdown(wait=True, cancel_futures=True)


def _pool_outcome(future: Future[_Outcome]) -> _Outcome:
    """The outcome of a finished future. :func:`execute_cell` never raises, so an exception here is the
    pool's: a worker that died (a crash in native code, the OOM killer, a kill) breaks the pool and every
    cell not finished yet fails with it; each is reported as a failure of its cell."""
    try:
        return future.result()
    except BrokenProcessPool:
        return _Outcome(
            "error", None, "BrokenProcessPool",
            "a worker process died (crashed or was killed) before this cell finished; the pool stopped",
        )  # fmt: skip
    except Exception as exc:  # noqa: BLE001 - e.g. an argument that does not pickle: reported per cell
        return _Outcome("error", None, type(exc).__name__, str(exc))


def _terminate(pool: ProcessPoolExecutor) -> None:
    """Stop a pool's workers at once (Python 3.11 has no public call for it: ``_processes`` is the
    executor's own map of worker processes)."""
    processes = getattr(pool, "_processes", None) or {}
    for process in list(processes.values()):
        process.terminate()
    for process in list(processes.values()):
        process.join(timeout=5)


def _run_ray(ref: str, jobs: list[Job], workers: int | None, address: str | None, finished: Finished) -> int:
    """The jobs as Ray tasks (``num_cpus=1`` each); returns the cluster's CPU count. Starts (and shuts
    down) a local instance unless Ray is already initialised in this process or ``address`` joins a
    cluster. The cell function must live in a module the Ray workers can import."""
    try:
        import ray
    except ImportError:
        raise AmosError(
            "the ray executor needs Ray: pip install 'amosctl[cluster]' (or pip install 'ray>=2.9')"
        ) from None

    started = False
    if not ray.is_initialized():
        if address in (None, "local"):
            ray.init(address="local", num_cpus=workers, include_dashboard=False, log_to_driver=False)
        else:
            ray.init(address=address, log_to_driver=False)
        started = True
    refs: dict[Any, str] = {}
    try:
        task = ray.remote(num_cpus=1, max_retries=0)(execute_cell)
        refs = {task.remote(ref, cell, wd): key for key, cell, wd in jobs}
        pending = list(refs)
        stop = False
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            for done in ready:
                try:
                    outcome = ray.get(done)
                except ray.exceptions.TaskCancelledError:
                    continue
                except ray.exceptions.RayError as exc:
                    outcome = _Outcome("error", None, type(exc).__name__, str(exc).splitlines()[0])
                if stop and outcome.status == "interrupted":
                    continue  # a running cell that the stop below cancelled
                if finished(refs[done], outcome) and not stop:
                    stop = True
                    for other in pending:
                        ray.cancel(other)
        return int(ray.cluster_resources().get("CPU", 1))
    except KeyboardInterrupt:
        for other in refs:
            ray.cancel(other, force=False)
        raise
    finally:
        if started:
            ray.shutdown()


__all__ = [
    "DEFAULT_START_METHOD",
    "EXECUTORS",
    "MAX_RESULT_BYTES",
    "Cell",
    "CellFailure",
    "CellFn",
    "ParamValue",
    "ProgressFn",
    "SweepFailed",
    "SweepInterrupted",
    "SweepProgress",
    "SweepResult",
    "canonical_json",
    "execute_cell",
    "fn_ref",
    "preload_of",
    "resolve_fn",
    "run_sweep",
]
