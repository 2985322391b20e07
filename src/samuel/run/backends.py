"""Evaluation backends behind one interface: ``map(function, tasks) -> results in order``,
and ``imap``, the same results as an iterator that gives each as soon as it and those
before it are done. A pool's or Dask's ``imap`` submits every task before it returns (the
learner submits a generation and then runs its observers while the workers start) and
its iterator's ``close`` cancels the tasks not yet started.

- ``SerialBackend``: every task in this process.
- ``PoolBackend``: a process pool (the default, every core), chunked, its workers kept for
  the whole run so compiled kernels load once per worker; chunks are pickled here as
  they are submitted and workers keep few garbage collections. A worker that dies
  (killed, out of memory) breaks the pool: the pool is rebuilt and the unfinished chunks
  run again.
- ``ThreadBackend``: threads of this process, on the caller's own plans (nothing is
  pickled or written back): the tasks take turns at Python and run the compiled episode
  loop, which releases the GIL, side by side (``samuel.cps.turns``). On two cores one
  run's generation gained more than on the pool, which pickles plans both ways and
  writes statistics back (README, Benchmarks: ``speedup_2_threads``); whole runs side by
  side (``samuel reproduce``) gained less, each run's Python waiting for the other's; a
  Python-stepped domain (Gymnasium) gains nothing.
- ``DaskBackend``: a Dask distributed cluster, for when one machine is not enough: a
  running scheduler (``tcp://HOST:PORT``) or a ``LocalCluster`` (``local``). Dask itself
  reruns the tasks of a worker that dies.

Results never depend on the backend or the split: every task carries its own episode
seeds, and the episodes of one plan stay together in one task.
"""

from __future__ import annotations

import contextlib
import logging
import multiprocessing
import os
import pickle
import signal
import sys
import threading
from collections import deque
from collections.abc import Callable, Generator, Iterable, Iterator, Sequence
from concurrent.futures import Future, ProcessPoolExecutor, ThreadPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from samuel.cps.turns import gates_closed, python_turn, release_turn, try_turn
from samuel.errors import DomainImportError, EvaluationError, SamuelError, one_line
from samuel.learn.allocation import raise_threshold

MAX_RESTARTS = 5
"""How many times a pool may break during one ``map`` (or ``imap``) before the run gives up."""


_ONE_THREAD = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def one_blas_thread() -> None:
    """One BLAS thread per process from here on (unless the user set otherwise).

    Effective only before numpy is first imported: workers call it as they start, the
    command line before anything loads numpy. The operators' matrix products are small
    (rules x a few hundred values); a thread per core gains nothing on them, and threads
    that spin while another process runs slow the products several times over: the
    operators of a late AUV generation took 1.1 to 1.2 s with the default threads, 0.5 to
    0.8 s with one, beside a training run on the other core."""
    for key in _ONE_THREAD:
        os.environ.setdefault(key, "1")


@contextlib.contextmanager
def children_without_sigint() -> Iterator[None]:
    """Worker processes started inside ignore SIGINT; this process does not, after.

    A Ctrl-C at the terminal goes to the whole process group: workers that took it printed
    their own KeyboardInterrupt tracebacks. A process started while SIGINT is ignored
    keeps it ignored (Python installs its KeyboardInterrupt handler only over the default
    disposition), so this process alone stops the run, and shuts its workers down after
    the tasks they are running. The block lasts while the processes are started, a few
    milliseconds; a signal mask would not do, as spawning resets it.
    """
    if threading.current_thread() is not threading.main_thread():
        yield  # signal handlers belong to the main thread
        return
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


def _quiet_cancelled_futures() -> None:
    """Keep the pool's manager thread from printing a traceback when a worker dies while
    this process cancels its futures (a SIGTERM to the whole process group, as
    ``timeout``, Slurm and ``docker stop`` send, in the first second of a run): its
    ``terminate_broken`` sets an exception on a future already cancelled and dies of
    ``InvalidStateError``. CPython 3.12 ignores that error there and carries on
    (gh-107219); on 3.11 the thread still ends there, and this only keeps its traceback
    from being printed (the run is stopping anyway). Every other thread exception is
    passed on, but the hook is process-wide: the same error of any other
    ``ProcessPoolExecutor`` in this process is not printed either."""
    if getattr(threading.excepthook, "_samuel", False):
        return
    previous = threading.excepthook

    def hook(args: threading.ExceptHookArgs) -> None:
        from concurrent.futures import InvalidStateError

        if isinstance(args.exc_value, InvalidStateError) and \
                type(args.thread).__name__ == "_ExecutorManagerThread":
            return
        previous(args)

    hook._samuel = True  # type: ignore[attr-defined]
    threading.excepthook = hook


def _script_hint() -> str:
    """Why a pool's workers die at once when it is started by a Python script: each
    spawned worker imports the script as ``__mp_main__``, and a script without the
    ``__main__`` guard starts its run again there (the CLI never does)."""
    main = sys.modules.get("__main__")
    path = getattr(main, "__file__", None)
    if not path or getattr(main, "__spec__", None) is not None:  # python -m, a session
        return ""
    try:
        with open(path, encoding="utf-8", errors="replace") as f:
            guarded = "__main__" in f.read()
    except OSError:
        guarded = False
    if guarded:  # (the samuel and pytest commands' scripts too): they died of another cause
        return ""
    return (f" (if {os.path.basename(path)} starts the run at its top level, put that "
            f"under if __name__ == \"__main__\": each worker imports the script)")


def _chunks(tasks: Sequence[Any], size: int) -> list[list[Any]]:
    return [list(tasks[i : i + size]) for i in range(0, len(tasks), size)]


PARENT_POLL_SECONDS = 1.0
"""How often a pool worker checks that the process that started it is alive."""


def _watch_parent(parent: int) -> None:
    """End this worker once its parent is gone: a parent killed outright (SIGKILL) runs no
    shutdown, and its workers lived on, orphaned, holding the run's output pipes open."""
    import time

    while os.getppid() == parent:
        time.sleep(PARENT_POLL_SECONDS)
    os._exit(1)


def _start_worker(parent: int) -> None:
    """A pool worker's initializer: few garbage collections, and an end with its parent."""
    raise_threshold()
    threading.Thread(target=_watch_parent, args=(parent,), daemon=True,
                     name="samuel-parent-watch").start()


def _run_chunk(fn: Callable[[Any], Any], chunk: list[Any]) -> list[Any]:
    return [fn(t) for t in chunk]


def _run_pickled(fn: Callable[[Any], Any], blob: bytes) -> list[Any]:
    return _run_chunk(fn, pickle.loads(blob))


def _chunk_size(n_tasks: int, workers: int) -> int:
    """About four chunks per worker: balance without much per-task overhead."""
    return max(1, n_tasks // (4 * workers))


class SerialBackend:
    """Run every task here, in order."""

    workers = 1
    name = "serial"

    def map(self, fn: Callable[[Any], Any], tasks: Iterable[Any]) -> list[Any]:
        return [fn(t) for t in tasks]

    def imap(self, fn: Callable[[Any], Any], tasks: Iterable[Any]) -> Iterator[Any]:
        return (fn(t) for t in tasks)

    def close(self) -> None:
        pass


class PoolBackend:
    """A process pool of spawned workers, reused across generations, that survives deaths.

    Tried and not kept: this process as one of the workers (one child fewer; it ran the
    last chunks no child had started). On two cores it was slower than two children with
    this process's own share time-sliced between them: 2 workers over 1, paired medians
    1.17 to 1.57 against 1.70 to 1.86. This process ran 4 or 5 of a generation's 8 chunks
    and then waited 0.1 to 0.4 s for its child; a kernel that releases the GIL and one BLAS
    thread here raised it from 1.17 to 1.33 and then 1.57, no further.
    """

    name = "pool"
    pickles_tasks = True
    """Tasks reach the workers pickled (the learner relies on it: ``Learner``)."""

    def __init__(self, workers: int | None = None) -> None:
        self.workers = workers or os.cpu_count() or 1
        self._pool: ProcessPoolExecutor | None = None
        self.restarts = 0
        """Pools replaced after a worker died (during a call, or between calls)."""

    def _executor(self) -> ProcessPoolExecutor:
        if self._pool is None:
            one_blas_thread()
            _quiet_cancelled_futures()
            ctx = multiprocessing.get_context("spawn")
            # workers keep few garbage collections all their life, not only inside a
            # task: unpickling chunks and pickling results otherwise ran young
            # collections and, every few generations, a full one over the worker's
            # memos (0.07 s in a per-task trace, a quarter of its share)
            with children_without_sigint():
                self._pool = ProcessPoolExecutor(self.workers, mp_context=ctx,
                                                 initializer=_start_worker,
                                                 initargs=(os.getpid(),))
                for _ in range(self.workers):  # every worker starts now, inside the block
                    self._pool.submit(int)
        return self._pool

    def worker_pids(self) -> list[int]:
        """Process ids of the live workers (for tests and diagnostics)."""
        pool = self._executor()
        return [p.pid for p in getattr(pool, "_processes", {}).values() if p.pid]

    def map(self, fn: Callable[[Any], Any], tasks: Iterable[Any]) -> list[Any]:
        return list(self.imap(fn, tasks))

    def imap(self, fn: Callable[[Any], Any], tasks: Iterable[Any]) -> Iterator[Any]:
        """The results in order, each as soon as it and those before it are done: the
        caller works on the first ones while the workers run the last. Every task is
        pickled and submitted by the time this returns (not when the first result is
        asked for), so the workers start at once and the caller may then change what
        the tasks hold (the learner adopts statistics into shared rules, and submits a
        generation before its observers run: ``Learner.run``). Closing the iterator
        early cancels the tasks not yet started."""
        tasks = list(tasks)
        chunks = _chunks(tasks, _chunk_size(len(tasks), self.workers))
        blobs: list[bytes | None] = [None] * len(chunks)
        try:
            futures: dict[int, Future] | None = self._launch(fn, chunks, blobs,
                                                             range(len(chunks)))
        except BrokenProcessPool:  # a worker died between calls: the results rerun all
            self._discard()
            self.restarts += 1  # a new pool, as when one dies during a call
            futures = None
        return _Results(self, fn, chunks, blobs, futures)

    def _launch(self, fn: Callable[[Any], Any], chunks: list[list[Any]],
                blobs: list[bytes | None], indices: Iterable[int]) -> dict[int, Future]:
        pool = self._executor()
        futures: dict[int, Future] = {}
        for i in indices:
            # pickled here as it is submitted (the workers start on the first while the
            # rest are pickled), not by the pool's feeder thread while a worker waits
            # for it: 0.40 s against 0.44 s a generation, paired
            if blobs[i] is None:
                blobs[i] = pickle.dumps(chunks[i], pickle.HIGHEST_PROTOCOL)
            futures[i] = pool.submit(_run_pickled, fn, blobs[i])
        return futures

    def _discard(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = None

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(cancel_futures=True)
            self._pool = None

    def terminate(self) -> None:
        """Stop now: kill the workers, their running tasks lost, and drop the pool (a new
        one starts if the backend is used again). For a stop with tasks minutes long
        (``samuel reproduce``'s runs, each kept as it ends): ``close`` waits for the running
        tasks and those queued to the workers, which the pool runs whatever is cancelled."""
        pool, self._pool = self._pool, None
        if pool is None:
            return
        workers = list(getattr(pool, "_processes", {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for p in workers:
            with contextlib.suppress(OSError, ValueError):
                p.kill()
        for p in workers:
            with contextlib.suppress(OSError, ValueError, AssertionError):
                p.join(5)


class _Submitted:
    """Results of tasks already submitted, as an iterator over ``self._gen``; ``close``
    (also when it was never iterated) cancels the tasks not yet started (``_cancel``)."""

    _gen: Generator[Any, None, None]

    def __iter__(self) -> Iterator[Any]:
        return self

    def __next__(self) -> Any:
        return next(self._gen)

    def close(self) -> None:
        self._gen.close()
        self._cancel()

    def _cancel(self) -> None:
        raise NotImplementedError


class _Results(_Submitted):
    """``PoolBackend.imap``'s results, in order; the unfinished chunks run again when the
    pool breaks."""

    def __init__(self, backend: PoolBackend, fn: Callable[[Any], Any],
                 chunks: list[list[Any]], blobs: list[bytes | None],
                 futures: dict[int, Future] | None) -> None:
        self._backend, self._fn, self._chunks, self._blobs = backend, fn, chunks, blobs
        self.futures = futures
        self._gen = self._run()

    def _cancel(self) -> None:
        for f in (self.futures or {}).values():
            f.cancel()
        self.futures = None

    def _run(self) -> Iterator[Any]:
        backend, chunks, blobs = self._backend, self._chunks, self._blobs
        results: list[list[Any] | None] = [None] * len(chunks)
        given = 0  # chunks handed to the caller
        breaks = 0
        try:
            while given < len(chunks):
                try:
                    if self.futures is None:
                        self.futures = backend._launch(self._fn, chunks, blobs, [
                            i for i, r in enumerate(results) if r is None])
                    futures = self.futures
                    for i in sorted(futures):
                        results[i] = futures[i].result()
                        while given < len(chunks) and results[given] is not None:
                            blobs[given] = None
                            yield from results[given]  # type: ignore[misc]
                            given += 1
                except BrokenProcessPool:
                    # keep what finished, rebuild the pool, run the rest again
                    for i, f in (self.futures or {}).items():
                        if results[i] is None and f.done() and not f.cancelled() \
                                and f.exception() is None:
                            results[i] = f.result()
                    backend._discard()
                    breaks += 1
                    backend.restarts += 1
                    if breaks > MAX_RESTARTS:
                        raise SamuelError(f"evaluation workers died {breaks} times in one "
                                          f"generation; giving up{_script_hint()}") from None
                self.futures = None
        finally:  # closed early (a stale prefetch, an error): free the workers
            self._cancel()


def _in_turn(fn: Callable[[Any], Any], task: Any) -> Any:
    with python_turn():
        return fn(task)


class ThreadBackend:
    """Tasks in a pool of threads of this process, kept for the whole run, on the
    caller's own objects: a task's plans are evaluated in place, as in ``SerialBackend``.
    A thread cannot die alone, so there is nothing to rerun; an error in a task is
    raised when its result is asked for, after the tasks already running have ended."""

    name = "threads"
    pickles_tasks = False
    runs_beside = True
    """Tasks run beside the caller's thread, on its plans (``Learner._prefetch``)."""

    def __init__(self, workers: int | None = None) -> None:
        self.workers = workers or os.cpu_count() or 1
        # one thread more than workers for tasks not in steps: while one waits for the
        # turn to do its Python, another runs its compiled loop (one AUV generation on 2
        # workers, 16 paired rounds each way: 1.59 and 1.64 over serial with 3 threads,
        # 1.53 with 2). Tasks in steps (a generation's) run on ``workers`` lanes of
        # ``_Pipeline``, which never wait for the turn while a loop is ready: 1.64 and
        # 1.62 against 1.58 and 1.56 for 3 threads; 1.70 and 1.74 on 2 lanes against
        # 1.68 and 1.67 on 3
        self._pool = ThreadPoolExecutor(self.workers + 1, thread_name_prefix="samuel-task")

    def map(self, fn: Callable[[Any], Any], tasks: Iterable[Any]) -> list[Any]:
        return list(self.imap(fn, tasks))

    def imap(self, fn: Callable[[Any], Any], tasks: Iterable[Any]) -> Iterator[Any]:
        """Every task submitted by the time this returns; results in order. While tasks
        submitted ahead may hold the threads (waiting at a ``WriteGate``), new tasks run
        one by one in the calling thread instead, with the same results."""
        if gates_closed():
            return iter([_in_turn(fn, t) for t in tasks])
        steps = getattr(fn, "steps", None)
        if steps is not None:
            return _Pipeline(self._pool, steps, list(tasks), self.workers).results()
        return _ThreadResults([self._pool.submit(_in_turn, fn, t) for t in tasks])

    def close(self) -> None:
        self._pool.shutdown(cancel_futures=True)


class _ThreadResults(_Submitted):
    """``ThreadBackend.imap``'s results, in order. Closing (an error, a run stopped)
    cancels the tasks not started and waits for the running ones: none is left changing
    the caller's plans after it."""

    def __init__(self, futures: list[Future], pipeline: _Pipeline | None = None) -> None:
        self._futures = futures
        self._pipeline = pipeline
        self._gen = self._run()

    def _run(self) -> Iterator[Any]:
        try:
            for f in self._futures:
                yield f.result()
        finally:  # a task failed, or the caller stopped early
            self._cancel()

    def _cancel(self) -> None:
        if self._pipeline is not None:
            self._pipeline.cancel()
        for f in self._futures:
            f.cancel()
        wait(self._futures)


class _Pipeline:
    """Tasks in steps (``samuel.cps.evaluate.Steps``) on ``lanes`` threads: a lane runs
    a task's Python when the turn is free (finishing tasks before starting new ones) and
    otherwise a compiled loop that is ready, so no lane waits for the turn while a loop
    could run. The results are the tasks' own, whatever the order the steps ran in."""

    def __init__(self, pool: ThreadPoolExecutor, steps: Callable[[Any], Any],
                 tasks: list[Any], lanes: int) -> None:
        self._steps, self._tasks = steps, tasks
        self.futures: list[Future] = [Future() for _ in tasks]
        self._gens: list[Any] = [None] * len(tasks)
        self._start = deque(range(len(tasks)))
        self._resume: deque[tuple[int, BaseException | None]] = deque()  # its loop's error
        self._loops: deque[tuple[int, Callable[[], None]]] = deque()  # (task, compiled loop)
        self._left = len(tasks)
        self._cond = threading.Condition()
        self._lanes = [pool.submit(self._lane) for _ in range(min(lanes, len(tasks)))]

    def results(self) -> Iterator[Any]:
        return _ThreadResults(self.futures, self)

    def cancel(self) -> None:
        """Start no more tasks; those started run to their end."""
        with self._cond:
            while self._start:
                i = self._start.popleft()
                self.futures[i].cancel()  # a Future of no executor: ``wait`` counts it
                self.futures[i].set_running_or_notify_cancel()  # done only once notified
                self._left -= 1
            self._cond.notify_all()
        wait(self._lanes)

    def _lane(self) -> None:
        while True:
            with self._cond:
                while True:
                    if self._left == 0:
                        return
                    if (self._resume or self._start) and try_turn():
                        python = True
                        item = (self._resume.popleft() if self._resume else
                                (self._start.popleft(), None))
                        break
                    if self._loops:
                        python, item = False, self._loops.popleft()
                        break
                    self._cond.wait(0.002)  # the turn may be freed outside the lanes
            if python:
                self._python(*item)
            else:
                i, loop = item
                err: BaseException | None = None
                try:
                    loop()
                except BaseException as e:  # noqa: BLE001 - thrown into its task
                    err = e
                with self._cond:
                    self._resume.append((i, err))
                    self._cond.notify_all()

    def _python(self, i: int, err: BaseException | None) -> None:
        """One task's Python up to its next compiled loop or its end, the turn held."""
        loop = None
        try:
            gen = self._gens[i]
            if gen is None:
                gen = self._gens[i] = self._steps(self._tasks[i])
                loop = next(gen)
            elif err is not None:
                loop = gen.throw(err)
            else:
                loop = gen.send(None)
        except StopIteration as stop:
            self.futures[i].set_result(stop.value)
        except BaseException as e:  # noqa: BLE001 - raised where the result is asked for
            self.futures[i].set_exception(e)
        finally:
            release_turn()
            with self._cond:
                if loop is not None:
                    self._loops.append((i, loop))
                else:
                    self._gens[i] = None
                    self._left -= 1
                self._cond.notify_all()


CONNECT_TIMEOUT = 10.0
"""Seconds a Dask scheduler has to answer ``DaskBackend``: to take the connection and
then to say it is a scheduler (Dask's ``Client`` bounds only the first)."""

SCHEDULER_FORMS = "tcp://HOST:PORT, HOST:PORT, ws://HOST:PORT or 'local' (a LocalCluster)"
"""The Dask scheduler addresses ``DaskBackend`` takes, for messages (and tls://, wss://
with certificates in Dask's configuration)."""


def check_scheduler(address: str) -> None:
    """Raise ``SamuelError`` naming ``address`` and what is accepted unless ``DaskBackend``
    can connect to it: 'local', or a scheme Dask connects with here (tcp, ws; tls and wss
    only with certificates in Dask's configuration) and HOST:PORT. Other schemes
    (inproc, ucx) and a missing host or port were tracebacks from Dask."""
    if address == "local":
        return
    scheme, sep, place = address.partition("://")
    if not sep:
        scheme, place = "tcp", address
    if scheme in ("tls", "wss"):
        why = _tls_problem(scheme)
        if why is not None:
            raise SamuelError(f"Dask scheduler address {address!r}: {why}")
    elif scheme == "inproc":
        why = "inproc:// reaches only a scheduler inside this process"
    elif not scheme:
        why = "it has no protocol before ://"
    elif scheme not in ("tcp", "ws"):
        why = f"{scheme}:// is not a protocol samuel connects to Dask with"
    else:
        why = None
    why = why or _host_port_problem(place)
    if why is not None:
        raise SamuelError(f"Dask scheduler address {address!r}: {why}; samuel takes "
                          f"{SCHEDULER_FORMS}")


def _host_port_problem(place: str) -> str | None:
    """What is wrong with the ``HOST:PORT`` of an address (``[IPV6]:PORT``), or None."""
    if place.startswith("["):
        host, bracket, port = place[1:].partition("]")
        if not bracket:
            return "an IPv6 host's ']' is missing"
        colon, port = port[:1], port[1:]
    else:
        host, colon, port = place.rpartition(":")
        if ":" in host:
            return "an IPv6 host goes in brackets, as tcp://[::1]:8786"
    if not colon:
        return "it has no :PORT"
    if not host:
        return "it has no host (127.0.0.1 for this machine)"
    if not (port.isascii() and port.isdigit() and 1 <= int(port) <= 65535):
        return f"port {port!r} is not a number in 1 .. 65535"
    return None


def _tls_problem(scheme: str) -> str | None:
    """Why a tls:// or wss:// address cannot work here (None: it can): samuel passes no
    certificates of its own, Dask's configuration must give them."""
    try:
        from distributed.security import Security

        context = Security().get_connection_args("client").get("ssl_context")
    except (OSError, ValueError) as e:  # a file named there that is missing or bad
        return f"{scheme}:// takes Dask's TLS settings, which do not load ({one_line(e)})"
    if context is None:
        return (f"{scheme}:// needs certificates, which samuel takes from Dask's "
                f"configuration, and it has none (set distributed.comm.tls.ca-file and "
                f".client.cert, e.g. DASK_DISTRIBUTED__COMM__TLS__CA_FILE=FILE), or use tcp://")
    return None


def _handshake(address: str, seconds: float) -> None:
    """Connect to ``address`` as a Dask client does, and hang up; ``SamuelError`` unless a
    scheduler answered within about ``seconds``. Dask's own connect bounds the connection
    by its timeout, not the handshake after it: something else listening there that said
    nothing held ``Client`` for ever. In a thread of its own (this one may be running an
    event loop already, as a notebook's)."""
    import asyncio

    from distributed.comm import connect
    from distributed.security import Security

    try:
        args = Security().get_connection_args("client")  # as Client's, from Dask's config
    except (OSError, ValueError) as e:
        raise SamuelError(f"Dask's TLS settings do not load ({one_line(e)})") from None

    async def probe() -> None:
        # a little after Dask's connect gives up on its own (nothing listening: its
        # error), so that this timeout is the handshake's
        comm = await asyncio.wait_for(connect(address, timeout=seconds, **args),
                                      seconds + 0.5)
        await comm.close()

    outcome: list[BaseException | None] = []

    def run() -> None:
        try:
            asyncio.run(probe())
        except BaseException as e:  # noqa: BLE001 - reported by the caller's thread
            outcome.append(e)
        else:
            outcome.append(None)

    thread = threading.Thread(target=run, daemon=True, name="samuel-dask-handshake")
    thread.start()
    thread.join()
    err = outcome[0] if outcome else None
    if err is None:
        return
    if isinstance(err, TimeoutError):  # (an OSError: first)
        raise SamuelError(f"no Dask scheduler answered at {address} within {seconds:g} s "
                          f"(something there took the connection and said nothing: is "
                          f"that a Dask scheduler's port?)") from None
    if isinstance(err, OSError):  # CommClosedError too: taken, and closed at once
        raise SamuelError(f"cannot reach the Dask scheduler at {address}: "
                          f"{one_line(err)}") from None
    if isinstance(err, Exception):  # another protocol's bytes read as a Dask message:
        # an SSH banner is a MemoryError, a frame of 2**61 bytes
        detail = "" if isinstance(err, MemoryError) else f" ({one_line(err)})"
        raise SamuelError(f"what answered at {address} is no Dask scheduler: it speaks "
                          f"another protocol{detail}") from None
    raise err


_QUIET_LOGGERS = ("distributed", "distributed.client")
_quiet_lock = threading.Lock()
_quiet_users = 0
_quiet_saved: dict[str, int] = {}


def _dask_logging_configured() -> bool:
    """The user set Dask's logging (``logging``, ``distributed.logging`` or a logging
    file in Dask's configuration): samuel leaves it as it is."""
    import dask

    return any(dask.config.get(key, None) is not None for key in
               ("logging", "distributed.logging", "distributed.logging-file-config"))


def _quiet_dask(on: bool) -> None:
    """Distributed's loggers of this process at ERROR while a Dask backend is open (on),
    as they were once none is (off). Its warnings and notes (a task cancelled by Ctrl-C,
    keys gathered again after a worker died) went to stderr between samuel's own lines;
    what goes wrong is samuel's one line, its errors still show."""
    global _quiet_users
    with _quiet_lock:
        if on:
            _quiet_users += 1
            if _quiet_users == 1:
                for name in _QUIET_LOGGERS:
                    log = logging.getLogger(name)
                    _quiet_saved[name] = log.level
                    if log.getEffectiveLevel() < logging.ERROR:
                        log.setLevel(logging.ERROR)
        elif _quiet_users:
            _quiet_users -= 1
            if _quiet_users == 0:
                for name, level in _quiet_saved.items():
                    logging.getLogger(name).setLevel(level)
                _quiet_saved.clear()


QUIET_WORKERS = "DASK_LOGGING__DISTRIBUTED"
"""The environment variable that gives a ``LocalCluster``'s worker processes their
distributed log level (``error`` unless it is set already)."""


class DaskBackend:
    """Tasks on a Dask distributed cluster, in chunks, results gathered in order.

    ``scheduler``: ``"local"`` starts a ``LocalCluster`` of ``workers`` single-threaded
    worker processes on this machine; otherwise the address of a running scheduler
    (``check_scheduler``), whose own workers do the tasks (``workers`` then only sizes
    the chunks while it has none). ``timeout``: how long it has to answer (seconds, or
    Dask's "10s"; default ``CONNECT_TIMEOUT``). Unless Dask's logging is configured,
    distributed's log lines below errors are kept off stderr while the backend is open
    (``_quiet_dask``), and off a ``LocalCluster``'s workers'.
    """

    name = "dask"
    pickles_tasks = True

    def __init__(self, scheduler: str, workers: int | None = None,
                 timeout: float | str | None = None) -> None:
        try:
            import dask
            from dask.distributed import Client, LocalCluster
            from dask.utils import parse_timedelta
        except ImportError:  # pragma: no cover - dask is a core dependency
            raise SamuelError("the Dask backend needs 'dask[distributed]' installed") from None
        check_scheduler(scheduler)
        seconds = CONNECT_TIMEOUT if timeout is None else parse_timedelta(timeout, "s")
        self._cluster = None
        self.scheduler = scheduler
        self._quiet = not _dask_logging_configured()
        if self._quiet:
            _quiet_dask(True)
        try:
            if scheduler == "local":
                n = workers or os.cpu_count() or 1
                one_blas_thread()
                quiet_workers = {f"distributed.nanny.pre-spawn-environ.{QUIET_WORKERS}":
                                 "error"} if self._quiet else {}
                with children_without_sigint(), dask.config.set(quiet_workers):
                    self._cluster = LocalCluster(
                        n_workers=n, threads_per_worker=1, processes=True,
                        dashboard_address=None,
                        silence_logs=logging.ERROR if self._quiet else logging.WARNING)
                self.client = Client(self._cluster)
            else:
                _handshake(scheduler, seconds)
                try:
                    self.client = Client(scheduler, timeout=seconds)
                except (OSError, TimeoutError, ValueError) as err:
                    raise SamuelError(f"cannot reach the Dask scheduler at {scheduler}: "
                                      f"{one_line(err)}") from None
        except BaseException:
            if self._cluster is not None:
                self._cluster.close()
            if self._quiet:
                _quiet_dask(False)
            raise
        self.workers = max(1, len(self.client.scheduler_info().get("workers", {})) or
                           (workers or 1))

    def workers_now(self) -> int:
        """The workers the scheduler has now (0: tasks wait for one to join)."""
        return len(self.client.scheduler_info().get("workers", {}))

    def map(self, fn: Callable[[Any], Any], tasks: Iterable[Any]) -> list[Any]:
        return list(self.imap(fn, tasks))

    def imap(self, fn: Callable[[Any], Any], tasks: Iterable[Any]) -> Iterator[Any]:
        tasks = list(tasks)
        n = max(1, self.workers_now() or self.workers)
        # pickled and submitted here, by the time this returns: the caller may then
        # change what the tasks hold (``PoolBackend.imap``)
        blobs = [pickle.dumps(c, pickle.HIGHEST_PROTOCOL)
                 for c in _chunks(tasks, _chunk_size(len(tasks), n))]
        futures = self.client.map(_run_pickled, [fn] * len(blobs), blobs, pure=False)
        return _DaskResults(self.client, futures, self.scheduler)

    def close(self) -> None:
        try:
            self.client.close()
            if self._cluster is not None:
                self._cluster.close()
        finally:
            if self._quiet:
                self._quiet = False
                _quiet_dask(False)


class _DaskResults(_Submitted):
    """``DaskBackend.imap``'s results, in order."""

    def __init__(self, client: Any, futures: list[Any], scheduler: str = "") -> None:
        self._client, self._futures = client, futures
        self._scheduler = scheduler
        self._gen = (item for f in futures for item in self._result(f))

    def _result(self, future: Any) -> list[Any]:
        """A chunk's results; what the cluster (not the task) raised, in one line: the
        finished generations are in the checkpoint, and ``--resume`` goes on from it."""
        try:
            return future.result()
        except DomainImportError as e:  # this process imports it: a worker not
            raise type(e)(f"a Dask worker: {e} (the workers need the module too: install "
                          f"it where they run, or start them with it on PYTHONPATH)"
                          ) from None
        except ModuleNotFoundError as e:  # the task unpickled on a worker without it
            raise SamuelError(f"a Dask worker cannot import module {e.name!r}: the workers "
                              f"need the domain's (or environment's) module too: install "
                              f"it where they run, or start them with it on PYTHONPATH"
                              ) from None
        except BaseException as e:  # noqa: BLE001 - the cluster's own errors, named (an
            kind = type(e).__name__  # asyncio CancelledError is no Exception); the
            # rest (the run's own errors, an interrupt) goes on as it is
            if kind == "KilledWorker":
                why = "Dask workers kept dying on a task (out of memory?)"
            elif kind in ("CommClosedError", "CancelledError", "FutureCancelledError",
                          "StreamClosedError") or isinstance(e, (OSError, TimeoutError)):
                why = f"the Dask scheduler at {self._scheduler} went away"
            else:
                raise
            try:
                detail = one_line(e)
            except Exception:  # noqa: BLE001 - a message that cannot print itself
                detail = kind
            raise EvaluationError(f"{why} ({detail}); the checkpoint keeps the finished "
                                  f"generations: --resume continues") from None

    def _cancel(self) -> None:
        self._client.cancel([f for f in self._futures if not f.done()])


BACKENDS = ("pool", "threads")
"""What ``--backend`` chooses among for more than one worker (the pool: the default)."""
MAX_WORKERS = 1024
"""Most workers a backend takes, asked for or by default: a pool starts that many processes
at once."""


def default_workers() -> int:
    """Every core, up to ``MAX_WORKERS``."""
    return min(os.cpu_count() or 1, MAX_WORKERS)


def make_backend(workers: int | None = None, scheduler: str | None = None,
                 backend: str | None = None):
    """The backend for ``--workers`` / ``--scheduler`` / ``--backend``.

    A scheduler selects Dask; otherwise one worker means serial, more (or ``None``: every
    core) a process pool, or threads with ``backend="threads"``.
    """
    if workers is not None and not 1 <= workers <= MAX_WORKERS:
        raise SamuelError(f"workers={workers} is out of range (1 to {MAX_WORKERS})")
    if backend is not None and backend not in BACKENDS:
        raise SamuelError(f"unknown backend {backend!r}: choose one of {', '.join(BACKENDS)}")
    if scheduler:
        if backend == "threads":
            raise SamuelError("--backend threads runs in this process: it takes no "
                              "--scheduler")
        return DaskBackend(scheduler, workers)
    n = workers if workers is not None else default_workers()
    if n <= 1:
        return SerialBackend()
    return ThreadBackend(n) if backend == "threads" else PoolBackend(n)
