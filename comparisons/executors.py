"""Where tasks run: in this process, in a pool of local processes, or on a Dask cluster, behind one interface.

An executor takes a function and a list of task arguments and yields ``(index, outcome)`` as tasks finish, in any
order. ``outcome`` is ``("ok", value)`` or ``("failed", reason)``: a task that raises is caught where it ran and
becomes a reason (one line, the exception's type and message), so one bad task never stops the others and the
exception need not travel back. Callers key everything on the task index, which is why results do not depend on
the executor, the number of workers or the order tasks finish in.

The Dask executor needs the optional ``distributed`` package (``pip install saltation[distributed]``); every
worker of the cluster must have saltation installed (the same version: the results say which code made them).
"""

from __future__ import annotations

import math
import os
import sys
import time
import traceback
from concurrent.futures import ProcessPoolExecutor, as_completed

__all__ = ["Executor", "SerialExecutor", "ProcessExecutor", "DaskExecutor", "make_executor", "scheduler_host_port",
           "probe_scheduler",
           "add_executor_arguments", "executor_from_args", "TaskProgress", "guarded", "worker_name"]

#: wall seconds allowed to reach a Dask scheduler before giving up
DASK_CONNECT_TIMEOUT = 30.0
#: Dask settings of the local clusters started here: no statistical profiler, and the event-loop tick and the
#: memory and system monitors at 1-2 s instead of 20-500 ms. An idle worker then costs a few thousandths of a core
#: instead of a few hundredths (and the scheduler process as much), which on a 2-core machine is taken from the tasks.
#: docs/sweeps.md gives the same settings for the workers of a cluster started with `dask worker`.
LOCAL_DASK_CONFIG = {"distributed.worker.profile.enabled": False, "distributed.admin.tick.interval": "1s",
                     "distributed.worker.memory.monitor-interval": "1s",
                     "distributed.admin.system-monitor.interval": "2s"}


def guarded(fn, task):
    """``("ok", fn(task))``, or ``("failed", reason)`` when it raises: runs on the worker."""
    try:
        return "ok", fn(task)
    except Exception as exc:   # a task's own failure is data; KeyboardInterrupt and SystemExit still stop it
        where = traceback.extract_tb(exc.__traceback__)[-1]
        text = " ".join(str(exc).split())
        return "failed", f"{type(exc).__name__}: {text} (at {os.path.basename(where.filename)}:{where.lineno})"


def worker_name() -> str:
    """Where this task runs, for its error messages: the Dask worker's address, else host and process id."""
    try:
        from distributed import get_worker
        return get_worker().address
    except (ImportError, ValueError):   # no distributed, or not inside a Dask task
        import socket
        return f"{socket.gethostname()} (process {os.getpid()})"


class Executor:
    """Runs tasks; ``name`` says where (for logs), ``workers`` how many run at once."""
    name = "executor"
    workers = 1

    def map_unordered(self, fn, tasks):
        """Yield ``(index, outcome)`` for every task of ``tasks`` as it finishes (see the module docstring)."""
        raise NotImplementedError

    def stream(self, fn, pull):
        """Yield ``(token, outcome)`` of tasks taken one at a time from ``pull()`` (a ``(token, task)``, or None for
        none now), as they finish: ``pull`` is called whenever a worker could take a task, so its caller can
        decide what runs next from the results so far; the stream ends when nothing runs and ``pull()`` gives
        None. Here in waves of :meth:`map_unordered`."""
        while True:
            wave = list(iter(pull, None))
            if not wave:
                return
            for i, outcome in self.map_unordered(fn, [task for _, task in wave]):
                yield wave[i][0], outcome

    def warm_up(self, fn, task) -> None:
        """Run ``fn(task)`` where the tasks will run, before them: it compiles or loads the kernels once. Here it
        runs in this process, whose forked workers inherit what it loaded."""
        fn(task)

    def close(self) -> None:
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


class SerialExecutor(Executor):
    """Every task in this process, in order."""
    name = "serial"

    def map_unordered(self, fn, tasks):
        for i, task in enumerate(tasks):
            yield i, guarded(fn, task)

    def stream(self, fn, pull):
        for token, task in iter(pull, None):
            yield token, guarded(fn, task)


class ProcessExecutor(Executor):
    """A pool of ``processes`` local processes, forked where the platform can (so they inherit the kernels the
    caller compiled or loaded before the first task)."""

    def __init__(self, processes: int):
        if not (isinstance(processes, int) and processes >= 1):
            raise ValueError(f"`processes` must be an integer >= 1 (got {processes!r})")
        self.workers = processes
        self.name = f"{processes} local processes"
        self._pool = None

    def _start(self):
        if self._pool is None:
            import multiprocessing
            try:
                ctx = multiprocessing.get_context("fork")
            except ValueError:
                ctx = None
            self._pool = ProcessPoolExecutor(max_workers=self.workers, mp_context=ctx)
        return self._pool

    def map_unordered(self, fn, tasks):
        pool = self._start()
        futures = {pool.submit(guarded, fn, task): i for i, task in enumerate(tasks)}
        try:
            for future in as_completed(futures):
                yield futures[future], future.result()
        finally:
            for future in futures:
                future.cancel()

    def stream(self, fn, pull):
        from concurrent.futures import FIRST_COMPLETED, wait
        pool = self._start()
        running = {}
        try:
            while True:
                while len(running) < 2 * self.workers:      # a task queued behind each running one, no more
                    item = pull()
                    if item is None:
                        break
                    running[pool.submit(guarded, fn, item[1])] = item[0]
                if not running:
                    return
                finished, _ = wait(running, return_when=FIRST_COMPLETED)
                for future in finished:
                    yield running.pop(future), future.result()
        finally:
            for future in running:
                future.cancel()

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


class DaskExecutor(Executor):
    """Tasks on a Dask cluster: the one at ``scheduler`` (an address such as ``tcp://host:8786``), or a local
    cluster of ``local_workers`` single-threaded worker processes started here (and stopped by :meth:`close`)."""

    def __init__(self, scheduler: str | None = None, local_workers: int | None = None):
        if (scheduler is None) == (local_workers is None):
            raise ValueError("a Dask executor needs exactly one of `scheduler` (an address) and `local_workers`")
        try:
            import distributed
        except ImportError:
            raise ValueError("the Dask executor needs the `distributed` package, which is not installed; "
                             "install it with `pip install saltation[distributed]` (or `pip install distributed`)"
                             ) from None
        self._distributed = distributed
        self._cluster = None
        if scheduler is not None:
            # a Client that fails to connect hangs for a minute in its own clean-up: it is made only once the
            # address parses and its port answers
            host, port = scheduler_host_port(scheduler)
            probe_scheduler(scheduler, host, port)
            try:
                self._client = distributed.Client(scheduler, timeout=DASK_CONNECT_TIMEOUT, set_as_default=False)
            except (OSError, TimeoutError) as exc:
                raise ValueError(f"cannot reach the Dask scheduler at `--scheduler` {scheduler!r} within "
                                 f"{DASK_CONNECT_TIMEOUT:g} s ({' '.join(str(exc).split())}); start it with "
                                 f"`dask scheduler` and give the address it prints") from None
            self.name = f"Dask scheduler {scheduler}"
        else:
            if not (isinstance(local_workers, int) and local_workers >= 1):
                raise ValueError(f"`local_workers` must be an integer >= 1 (got {local_workers!r})")
            import logging

            import dask
            with dask.config.set(LOCAL_DASK_CONFIG):   # read by the scheduler and nannies here, sent to the workers
                self._cluster = distributed.LocalCluster(n_workers=local_workers, threads_per_worker=1,
                                                         processes=True, dashboard_address=None,
                                                         silence_logs=logging.ERROR)
                self._client = distributed.Client(self._cluster, set_as_default=False)
            self.name = f"local Dask cluster of {local_workers} workers"
        self.workers = max(1, sum(self._client.nthreads().values()))

    def warm_up(self, fn, task) -> None:
        """Run ``fn(task)`` on every worker (each process loads the kernels from its own cache)."""
        for worker, (state, reason) in self._client.run(guarded, fn, task).items():
            if state != "ok":
                raise RuntimeError(f"Dask worker {worker} cannot run the tasks: {reason}")

    def map_unordered(self, fn, tasks):
        futures = {self._client.submit(guarded, fn, task, pure=False): i for i, task in enumerate(tasks)}
        try:
            for future in self._distributed.as_completed(list(futures), loop=self._client.loop):
                i = futures[future]
                try:
                    yield i, future.result()
                except Exception as exc:   # the worker died (KilledWorker) or could not unpickle the task
                    yield i, _lost_on_the_cluster(exc)
        finally:
            for future in futures:
                future.cancel()

    def stream(self, fn, pull):
        running = {}
        queue = self._distributed.as_completed(loop=self._client.loop)

        def fill():
            while len(running) < 2 * self.workers:
                item = pull()
                if item is None:
                    return
                future = self._client.submit(guarded, fn, item[1], pure=False)
                running[future] = item[0]
                queue.add(future)

        fill()
        try:
            for future in queue:
                token = running.pop(future)
                try:
                    outcome = future.result()
                except Exception as exc:   # the worker died (KilledWorker) or could not unpickle the task
                    outcome = _lost_on_the_cluster(exc)
                yield token, outcome
                fill()
        finally:
            for future in running:
                future.cancel()

    def close(self) -> None:
        self._client.close()
        if self._cluster is not None:
            self._cluster.close()


def _lost_on_the_cluster(exc) -> tuple:
    """The failed outcome of a task whose worker died or could not unpickle it."""
    return "failed", f"{type(exc).__name__} on the Dask cluster: {' '.join(str(exc).split())}"


def scheduler_host_port(address: str):
    """(host, port) of a Dask scheduler address such as ``tcp://10.0.0.1:8786``; ValueError naming the address."""
    from distributed.comm.addressing import parse_address, parse_host_port
    try:
        scheme, location = parse_address(address.strip())
        if scheme != "tcp":   # the client is made without TLS credentials or other transports
            raise ValueError(f"the scheme {scheme!r} is not supported; tcp is")
        host, port = parse_host_port(location)
    except (ValueError, TypeError) as exc:
        raise ValueError(f"`--scheduler` must be the address of a Dask scheduler, e.g. tcp://host:8786 (got "
                         f"{address!r}: {' '.join(str(exc).split())})") from None
    if not host or not 0 < int(port) < 65536:
        raise ValueError(f"`--scheduler` must be the address of a Dask scheduler, e.g. tcp://host:8786 (got "
                         f"{address!r}: host {host!r}, port {port!r})")
    return host, int(port)


def probe_scheduler(address: str, host: str, port: int, timeout: float | None = None) -> None:
    """Open and close one TCP connection to the scheduler's port within ``timeout`` [s] (default
    DASK_CONNECT_TIMEOUT); ValueError saying what happened and after how long."""
    import socket
    timeout = DASK_CONNECT_TIMEOUT if timeout is None else timeout
    t0 = time.monotonic()
    try:
        socket.create_connection((host, port), timeout=timeout).close()
    except socket.timeout:
        reason = "no answer"
    except socket.gaierror as exc:
        reason = f"unknown host {host!r} ({exc.strerror or exc})"
    except OSError as exc:
        reason = (exc.strerror or str(exc)).lower()
    else:
        reason = _dask_handshake(address, max(timeout - (time.monotonic() - t0), 0.1))
        if reason is None:
            return
    raise ValueError(f"cannot reach the Dask scheduler at `--scheduler` {address!r}: {reason} after "
                     f"{time.monotonic() - t0:.1f} s (tried for up to {timeout:g} s); start it with `dask scheduler` "
                     f"and give the address it prints")


def _dask_handshake(address: str, timeout: float):
    """None when a Dask server answers Dask's handshake at ``address`` within ``timeout`` [s], else what went wrong
    (a port that accepts connections may belong to something else, whose bytes Dask cannot read)."""
    import asyncio
    from distributed.comm import connect

    async def shake():
        comm = await connect(address.strip(), timeout=timeout)
        await comm.close()

    try:
        asyncio.run(asyncio.wait_for(shake(), timeout))
    except (asyncio.TimeoutError, TimeoutError):
        return "the port accepts connections but no Dask server answers"
    except Exception as exc:  # noqa: BLE001 - whatever the other end sent, it is not a Dask scheduler
        return f"the port accepts connections but no Dask server answers ({type(exc).__name__})"
    return None


def make_executor(processes: int | None = None, scheduler: str | None = None,
                  dask_workers: int | None = None) -> Executor:
    """The executor the options ask for: Dask when ``scheduler`` or ``dask_workers`` is given, else ``processes``
    local processes (1: this process; None: all cores)."""
    if scheduler is not None or dask_workers is not None:
        return DaskExecutor(scheduler=scheduler, local_workers=dask_workers)
    if processes is None:
        processes = os.cpu_count() or 1
    return SerialExecutor() if processes == 1 else ProcessExecutor(processes)


def add_executor_arguments(parser, processes_help: str | None) -> None:
    """``--processes``, ``--scheduler`` and ``--dask-workers`` (at most one of them) on an argparse parser;
    ``processes_help`` None leaves ``--processes`` out (a command that has its own)."""
    from salt_core.cli import integer_argument
    group = parser.add_mutually_exclusive_group()
    if processes_help is not None:
        group.add_argument("--processes", type=integer_argument("--processes", 1, 1024), default=None, metavar="P",
                           help=processes_help)
    group.add_argument("--scheduler", metavar="ADDRESS", default=None,
                       help="run the tasks on the Dask cluster of this scheduler (e.g. tcp://10.0.0.1:8786); "
                            "needs `pip install saltation[distributed]`")
    group.add_argument("--dask-workers", type=integer_argument("--dask-workers", 1, 1024), default=None,
                       dest="dask_workers", metavar="N", help="run the tasks on a local Dask cluster of N workers")


def executor_from_args(args, default_processes: int | None = None) -> Executor:
    """The executor of parsed :func:`add_executor_arguments` options."""
    scheduler = args.scheduler
    if scheduler is not None and not scheduler.strip():
        from salt_core.cli import UsageError
        raise UsageError(f"`--scheduler` must be the address of a Dask scheduler, e.g. tcp://host:8786 "
                         f"(got {scheduler!r})")
    processes = getattr(args, "processes", None)
    processes = processes if processes is not None else default_processes
    return make_executor(processes, scheduler, args.dask_workers)


class TaskProgress:
    """Progress of a batch of tasks on ``stream`` (stderr): a tqdm bar (counts, rate, ETA) on a terminal, otherwise
    one line per finished batch of about a twentieth of the tasks (at least one task, at most one line a second
    unless the batch is the last)."""

    def __init__(self, label: str, total: int, done: int = 0, stream=None, terminal: bool | None = None):
        self.label, self.total, self.done, self.failed = label, total, done, 0
        self.stream = sys.stderr if stream is None else stream
        if terminal is None:
            terminal = bool(getattr(self.stream, "isatty", lambda: False)())
        self._bar = None
        self._t0 = time.monotonic()
        self._start = done
        self._step = max(1, math.ceil(total / 20))
        self._next = done + self._step
        self._last_line = -math.inf
        if terminal and total > done:
            from tqdm import tqdm
            self._bar = tqdm(total=total, initial=done, desc=label, unit="task", file=self.stream,
                             dynamic_ncols=True, leave=False)

    def grow(self, total: int) -> None:
        """Raise the total to ``total`` (tasks that finished ones made known)."""
        if total > self.total:
            self.total = total
            self._step = max(1, math.ceil(total / 20))
            self._next = self.done + self._step
            if self._bar is not None:
                self._bar.total = total
                self._bar.refresh()

    def advance(self, failed: bool = False) -> None:
        self.done += 1
        self.failed += bool(failed)
        if self._bar is not None:
            self._bar.update(1)
            if self.failed:
                self._bar.set_postfix(failed=self.failed, refresh=False)
            return
        now = time.monotonic()
        if self.done >= self.total or (self.done >= self._next and now - self._last_line >= 1.0):
            self._next = self.done + self._step
            self._last_line = now
            self.stream.write(self.line() + "\n")
            self.stream.flush()

    def line(self) -> str:
        elapsed = time.monotonic() - self._t0
        made = self.done - self._start
        rate = made / elapsed if elapsed > 0 else math.nan
        left = self.total - self.done
        eta = f", ETA {left / rate:.0f} s" if left and made and rate > 0 else ""
        failed = f", {self.failed} failed" if self.failed else ""
        return (f"{self.label}: {self.done} of {self.total} tasks{failed} ({rate:.3g} tasks/s over "
                f"{elapsed:.0f} s{eta})")

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None
