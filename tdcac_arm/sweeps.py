"""Parameter sweeps: parsing ``--param``, checking every combination, and the executors.

Owns :func:`sweep` and :func:`parse_param`, the grid check (every combination of a
sweep's values is validated before any run, one rule for every executor: a bad value is a
ConfigError, never an error row), :func:`swept_controller`, :func:`check_workers`, the
picklable top-level job functions (``_job``, ``_batch_job``) and the worker handling of
the process pool (interrupts, parent-death guard, ending a pool at once) and of dask.

Sweeps run one process per job by default (``concurrent.futures``), on a
dask.distributed cluster, or batched (``batch``: runs that differ only in the swept
controller's gains are stepped together in this process, the ABA of the whole batch on
``workers`` threads; see tdcac_arm.batch). Every job is a pure function of (scenario,
overrides, controller), with the scenario's seed, so results are bit-identical with
serial, process and dask; the batch executor gives the same max errors bit for bit and
RMS errors to 1e-12.
"""

from __future__ import annotations

import contextlib
import itertools
import math
import os
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Any, Callable, Iterable

from .errors import ConfigError, TdcacError
from .scenario import Scenario, load_scenario

__all__ = ["sweep", "parse_param", "swept_controller", "check_workers", "MAX_WORKERS",
           "MAX_RUNS", "DASK_TIMEOUT"]

MAX_WORKERS = 256  # --workers above this is refused; the processes used are also capped at
#                    the CPU count and the number of runs (results do not depend on it)
MAX_RUNS = 10_000  # sweep grid size: every combination is validated before any run
DASK_TIMEOUT = 10.0  # s to connect to a dask scheduler


def parse_param(text: str) -> tuple[str, list[Any]]:
    """``key=v1,v2,...`` -> (key, [values]); values parsed as integers, floats (``inf``
    allowed, ``nan`` refused), ``true``/``false`` as booleans, anything else as text."""
    if "=" not in text:
        raise ConfigError("--param", text, "expected KEY=V1,V2,... e.g. controllers.tdcac.gamma=10,100")
    key, _, vals = text.partition("=")
    key = key.strip()
    if not key:
        raise ConfigError("--param", text, "expected KEY=V1,V2,... with a non-empty KEY")
    values: list[Any] = []
    for v in vals.split(","):
        v = v.strip()
        if not v:
            raise ConfigError(f"--param {key}", vals, "empty value in the list")
        if v.lower() in ("true", "false"):
            values.append(v.lower() == "true")
            continue
        try:
            x: Any = int(v) if v.lstrip("+-").isdigit() else float(v)
        except ValueError:
            x = v
        if isinstance(x, float) and math.isnan(x):
            raise ConfigError(f"--param {key}", v, "a number (not NaN), true/false or a name")
        values.append(x)
    return key, values


def _job(args: tuple[str, dict, str]) -> dict:
    scenario, overrides, controller = args
    try:
        sc = load_scenario(scenario, overrides)
        return {"params": overrides, **sc.run(controller).summary(sc.settle, sc.window)}
    except TdcacError as exc:  # a failure while running (validation was done up front)
        return {"params": overrides, "error": str(exc), "diverged": None}


def _batch_job(args: tuple[str, list[dict], str, int]) -> list[dict]:
    """One batch of runs that differ only in the gains of ``controller``."""
    from .batch import simulate_batch

    scenario, overrides, controller, threads = args
    sc = load_scenario(scenario)
    prefix = f"controllers.{controller}."
    ctls = [sc.controller(controller, {k[len(prefix):]: v for k, v in ov.items()})
            for ov in overrides]
    rows = simulate_batch(sc.robot, ctls, sc.trajectory, sc.duration, options=sc.options,
                          settle=sc.settle, threads=threads)
    return [{"params": ov, **row} for ov, row in zip(overrides, rows)]


def _ignore_interrupts(parent: int | None = None) -> None:
    """Pool worker initializer: Ctrl-C reaches the whole process group; only the parent
    handles it (and ends the workers), so no worker prints a traceback. A worker also dies
    with its parent (``parent``: its pid), even one killed by SIGKILL: Linux
    ``prctl(PR_SET_PDEATHSIG, SIGKILL)``, and everywhere a daemon thread that exits the
    worker once the parent is gone."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if parent is None:
        return
    _parent_death_guard(parent)


def _parent_alive(parent: int, ppid: int) -> bool:
    if os.getppid() != ppid:  # re-parented: the process that forked us is gone
        return False
    try:
        os.kill(parent, 0)
    except ProcessLookupError:
        return False
    except OSError:  # exists, not ours to signal
        pass
    return True


def _parent_death_guard(parent: int, interval: float = 0.5) -> None:
    import signal
    import sys
    import threading
    import time

    ppid = os.getppid()
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGKILL), 0, 0, 0)  # PR_SET_PDEATHSIG
        except (OSError, AttributeError):  # pragma: no cover
            pass
    if not _parent_alive(parent, ppid):  # died before the guard was set
        os._exit(1)

    def watch() -> None:
        while _parent_alive(parent, ppid):
            time.sleep(interval)
        os._exit(1)

    threading.Thread(target=watch, name="tdcac-parent-guard", daemon=True).start()


def check_workers(workers: Any, jobs: int | None = None) -> int:
    """``workers`` checked (an integer in [1, MAX_WORKERS]) and capped at the CPU count and
    at ``jobs``: the number of processes or threads actually used."""
    if isinstance(workers, bool) or not isinstance(workers, int) or not 1 <= workers <= MAX_WORKERS:
        raise ConfigError("--workers", workers, f"an integer from 1 to {MAX_WORKERS} (the "
                          f"processes used are capped at the CPU count, {os.cpu_count() or 1})")
    return max(1, min(workers, os.cpu_count() or 1, jobs or workers))


def _check_grid(scenario: str, params: dict[str, list[Any]], controller: str | None,
                executor: str) -> tuple[Scenario, str, list[tuple[str, dict, str]]]:
    """Every combination's scenario validated (cheap beside a run) before any run."""
    if executor not in ("process", "serial", "dask", "batch"):
        raise ConfigError("--executor", executor, "allowed: process, serial, dask, batch")
    if not isinstance(params, dict) or not params:
        raise ConfigError("--param", params, "at least one KEY=V1,V2,...")
    for k, vals in params.items():
        if not isinstance(vals, list) or not vals:
            raise ConfigError(f"--param {k}", vals, "a non-empty list of values")
    sc = load_scenario(scenario)
    keys = list(params)
    controller = swept_controller(sc, keys, controller)
    prefix = f"controllers.{controller}."
    if executor == "batch":
        bad = [k for k in keys if not k.startswith(prefix)]
        if bad:
            raise ConfigError("--param", bad[0], f"the batch executor sweeps gains of the swept "
                              f"controller only (keys {prefix}*); use --executor process")
    size = math.prod(len(params[k]) for k in keys)
    if size > MAX_RUNS:
        raise ConfigError("--param", f"{size} combinations", f"at most {MAX_RUNS} runs per sweep")
    jobs = [(scenario, dict(zip(keys, combo)), controller)
            for combo in itertools.product(*(params[k] for k in keys))]
    # gains of the swept controller only (the usual sweep): building that controller is the
    # whole check and takes microseconds; any other key: the whole scenario, ~5 ms each
    gains_only = all(k.startswith(prefix) and k.count(".") == 2 for k in keys)
    for _, overrides, _ in jobs:
        try:
            if gains_only:
                sc.controller(controller, {k[len(prefix):]: v for k, v in overrides.items()})
            else:
                joints = load_scenario(scenario, overrides).robot.joint_names
                if list(joints) != list(sc.robot.joint_names):
                    # the sweep's header names one set of joints for every run
                    raise ConfigError("--param", ", ".join(keys), f"changes the robot's joints "
                                      f"(from {', '.join(sc.robot.joint_names)} to "
                                      f"{', '.join(joints)}); a sweep compares runs on the "
                                      "same joints: sweep each robot in its own command")
        except TdcacError as exc:
            raise _with_combo(exc, overrides) from None
    return sc, controller, jobs


def swept_controller(sc: Scenario, keys: Iterable[str], controller: str | None = None) -> str:
    """The controller a sweep of ``keys`` runs: ``controller`` if given, else the one the
    ``controllers.<key>.*`` parameters name, else the scenario's first. A swept parameter
    always belongs to the controller run: one naming another controller (than the given
    one, or than another parameter names), or a controller the scenario does not run, is
    a ConfigError, never a sweep that changes nothing."""
    from .errors import close_matches, did_you_mean

    named: dict[str, str] = {}  # controller key -> first parameter naming it
    for k in keys:
        parts = k.split(".")
        if parts[0] == "controllers" and len(parts) > 1:
            named.setdefault(parts[1], k)
    for name, k in named.items():
        if name not in sc.controller_names:
            raise ConfigError("--param", k, f"scenario {sc.name} runs no controller {name!r}"
                              f"{did_you_mean(close_matches(name, sc.controller_names))} "
                              f"(its controllers: {', '.join(sc.controller_names)})")
    if controller is not None:
        sc.controller(controller)  # an unknown controller fails now
        for name, k in named.items():
            if name != controller:
                raise ConfigError("--param", k, f"the sweep runs --controller {controller}, so "
                                  f"a parameter of {name!r} would change nothing; sweep "
                                  f"{name} (--controller {name}, or no --controller)")
        return controller
    if len(named) > 1:
        raise ConfigError("--param", ", ".join(named.values()), f"names controllers "
                          f"{' and '.join(map(repr, named))}; a sweep runs one controller: "
                          "sweep each in its own command")
    return next(iter(named), sc.controller_names[0])


def _with_combo(exc: TdcacError, overrides: dict) -> TdcacError:
    """A ConfigError with the failing combination of swept values named in its message
    (other errors already name the value)."""
    if not isinstance(exc, ConfigError):
        return exc
    combo = ", ".join(f"{k}={v!r}" for k, v in overrides.items())
    return type(exc)(exc.field, exc.value, f"{exc.allowed} (sweep combination {combo})")


def sweep(scenario: str, params: dict[str, list[Any]], controller: str | None = None, *,
          executor: str = "process", workers: int = 2, scheduler: str | None = None,
          progress: Callable[[int, int], None] | None = None,
          scheduler_timeout: float = DASK_TIMEOUT) -> dict:
    """Run the cartesian product of ``params`` (dotted keys) on one controller: the one
    the ``controllers.<key>.*`` parameters name, ``controller``, or the scenario's first
    (:func:`swept_controller`). Max and RMS |e| per joint are in rad or m (``joint_types``).

    Every combination is validated before the first run, the same for every executor: a
    bad value is a ConfigError, never an error row. ``workers``: at most that many
    processes (``process``) or threads (``batch``), capped at the CPU count;
    ``scheduler_timeout``: s to connect to the dask scheduler."""
    check_workers(workers)
    sc, controller, jobs = _check_grid(scenario, params, controller, executor)
    n_workers = check_workers(workers, len(jobs))
    keys = list(params)
    if executor == "batch":
        # one process: the whole batch's ABA runs on `workers` threads (measured faster
        # than a batch per process, whose Python parts then compete for the same cores)
        rows = _batch_job((scenario, [j[1] for j in jobs], controller, n_workers))
        if progress:
            progress(len(jobs), len(jobs))
    elif executor == "serial":
        rows = []
        for i, j in enumerate(jobs):
            rows.append(_job(j))
            if progress:
                progress(i + 1, len(jobs))
    elif executor == "process":
        rows = _process_pool(jobs, n_workers, progress)
    else:
        rows = _dask(jobs, scheduler, scheduler_timeout)
    return {"scenario": sc.name, "controller": controller, "joints": sc.robot.joint_names,
            "joint_types": list(sc.robot.joint_kinds), "params": keys, "runs": rows}


def _process_pool(jobs: list, workers: int, progress: Callable[[int, int], None] | None) -> list:
    pool = ProcessPoolExecutor(max_workers=workers, initializer=_ignore_interrupts,
                               initargs=(os.getpid(),))
    rows = []
    try:
        for i, row in enumerate(pool.map(_job, jobs)):
            rows.append(row)
            if progress:
                progress(i + 1, len(jobs))
    except BrokenProcessPool as exc:  # a worker was killed (out of memory, a signal)
        _end_pool(pool)
        raise TdcacError(f"a sweep worker process died ({exc}); rerun with fewer --workers "
                         "or --executor serial") from None
    except BaseException:  # Ctrl-C, SIGTERM: do not wait for the running jobs
        _end_pool(pool)
        raise
    pool.shutdown()
    return rows


def _end_pool(pool: ProcessPoolExecutor) -> None:
    """End a pool at once, its workers gone when this returns (SIGINT and SIGTERM are held
    meanwhile, so a second Ctrl-C cannot leave them running; it is delivered after)."""
    import signal

    blockable = hasattr(signal, "pthread_sigmask")
    if blockable:
        old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
    try:
        procs = list((getattr(pool, "_processes", None) or {}).values())  # None after shutdown
        for proc in procs:
            with contextlib.suppress(Exception):
                proc.terminate()
        with contextlib.suppress(Exception):
            pool.shutdown(wait=False, cancel_futures=True)
        for proc in procs:
            with contextlib.suppress(Exception):
                proc.join(2.0)
                if proc.is_alive():
                    proc.kill()
                    proc.join(1.0)
        thread = getattr(pool, "_executor_manager_thread", None)
        if thread is not None:
            with contextlib.suppress(Exception):
                thread.join(2.0)
    finally:
        if blockable:
            signal.pthread_sigmask(signal.SIG_SETMASK, old)


def _dask(jobs: list, scheduler: str | None, timeout: float) -> list:
    try:
        from dask.distributed import Client
    except ImportError:
        raise ConfigError("--executor", "dask", "needs dask[distributed]: "
                          "pip install 'tdcac_arm[dask]'") from None
    if not scheduler or not isinstance(scheduler, str):
        raise ConfigError("--scheduler", scheduler, "the dask executor needs a scheduler "
                          "address, e.g. tcp://127.0.0.1:8786")
    if isinstance(timeout, bool) or not isinstance(timeout, (int, float)) or \
            not 0 < timeout <= 3600:
        raise ConfigError("--scheduler-timeout", timeout, "seconds in (0, 3600]")
    try:
        client = Client(scheduler, timeout=timeout)
    except (OSError, ValueError, TypeError, TimeoutError) as exc:
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ConfigError("--scheduler", scheduler, f"no dask scheduler reachable there within "
                          f"{timeout:g} s ({msg}); expected e.g. tcp://HOST:8786") from None
    with client:
        try:  # a scheduler without workers would leave gather waiting for ever
            client.wait_for_workers(1, timeout=timeout)
        except (TimeoutError, OSError):
            raise ConfigError("--scheduler", scheduler, f"the scheduler has no worker after "
                              f"{timeout:g} s; start one (dask worker {scheduler})") from None
        return client.gather(client.map(_job, jobs, pure=False))
