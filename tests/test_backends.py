"""Evaluation backends: same results whatever the backend, and surviving dead workers.

The Dask tests start a real ``dask scheduler`` and two ``dask worker`` processes on
127.0.0.1 and stop them at the end.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from samuel import domains
from samuel.errors import EvaluationError
from samuel.lang.format import format_plan
from samuel.learn.loop import Learner, initial_population
from samuel.learn.settings import LearnSettings
from samuel.learn.worker import generation_task
from samuel.run.backends import DaskBackend, PoolBackend, SerialBackend

HERE = Path(__file__).resolve().parent
SETTINGS = dict(population=12, episodes=5, generations=4, test_interval=2, test_episodes=20,
                seed=11)


def _run(backend) -> tuple[list[str], list[dict]]:
    d = domains.make("reach")
    s = LearnSettings(**SETTINGS)
    learner = Learner(d, s, initial_population(d, s), backend=backend)
    best = learner.run()
    return [format_plan(best)] + [format_plan(p) for p in learner.population], learner.history


@pytest.fixture(scope="module")
def serial_result():
    return _run(SerialBackend())


class _CopyingBackend:
    """A backend that does not say it pickles its tasks and does: each plan comes back
    from a copy, as from another process."""

    workers = 2

    def map(self, fn, tasks):
        import pickle

        return [fn(pickle.loads(pickle.dumps(t))) for t in tasks]


def test_a_backend_that_copies_tasks_unannounced_gives_the_serial_run(serial_result):
    """The learner trusts a plan evaluated in place to hold its statistics only when the
    result names that very plan; a copy's statistics are adopted."""
    assert _run(_CopyingBackend()) == serial_result
    assert _run(None) == serial_result


def _square_or_die(task):
    """Square a number; the first time it meets a marker task, kill its own process."""
    value, marker = task
    if marker and not os.path.exists(marker):
        Path(marker).write_text("died once")
        os.kill(os.getpid(), signal.SIGKILL)
    return value * value


@pytest.mark.parametrize("workers", [1, 2])
def test_pool_gives_the_serial_run(serial_result, workers: int) -> None:
    backend = PoolBackend(workers)
    try:
        assert _run(backend) == serial_result
    finally:
        backend.close()


def test_pool_reruns_the_tasks_of_a_killed_worker(tmp_path: Path) -> None:
    marker = str(tmp_path / "marker")
    tasks = [(i, marker if i == 7 else "") for i in range(40)]
    backend = PoolBackend(2)
    try:
        assert backend.map(_square_or_die, tasks) == [i * i for i in range(40)]
        assert backend.restarts == 1
        assert Path(marker).exists()
        assert backend.map(_square_or_die, tasks[:3]) == [0, 1, 4]  # the pool lives on
    finally:
        backend.close()


def test_a_worker_killed_between_calls_is_a_restart_too() -> None:
    """The pool found broken when the next call submits: all its tasks run on a new pool,
    counted in ``restarts`` as a death during a call is."""
    backend = PoolBackend(2)
    try:
        assert backend.map(_square_or_die, [(i, "") for i in range(4)]) == [0, 1, 4, 9]
        os.kill(backend.worker_pids()[0], signal.SIGKILL)
        deadline = time.time() + 10
        while not getattr(backend._pool, "_broken", False) and time.time() < deadline:
            time.sleep(0.02)  # the pool's manager thread notices the death
        assert backend.map(_square_or_die, [(i, "") for i in range(6)]) == \
            [i * i for i in range(6)]
        assert backend.restarts == 1
    finally:
        backend.close()


def _sigint_disposition(_task) -> str:
    return repr(signal.getsignal(signal.SIGINT))


def test_pool_workers_leave_ctrl_c_to_this_process() -> None:
    """A Ctrl-C reaches the whole process group: the workers ignore it (no tracebacks of
    theirs), this process keeps its KeyboardInterrupt."""
    before = signal.getsignal(signal.SIGINT)
    backend = PoolBackend(2)
    try:
        got = set(backend.map(_sigint_disposition, list(range(8))))
    finally:
        backend.close()
    assert got == {repr(signal.SIG_IGN)}
    assert signal.getsignal(signal.SIGINT) is before


def _stop_a_long_run(tmp_path: Path, how) -> tuple[subprocess.Popen, str, list[str]]:
    """A two-worker run, stopped by ``how(proc)`` once it has a checkpoint: the process, its
    stderr, and its pool workers' pids, waited for (up to 30 s) to be gone."""
    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "samuel.cli", "train", "reach",
                             "--generations", "100000", "--population", "8", "--episodes",
                             "4", "--workers", "2", "--quiet", "--out", str(out)],
                            stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while not (out / "checkpoint.json").exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        assert (out / "checkpoint.json").exists()
        workers = [w for w in subprocess.run(["pgrep", "-P", str(proc.pid)],
                                             capture_output=True, text=True).stdout.split()
                   if "spawn_main" in Path(f"/proc/{w}/cmdline").read_text()]
        assert len(workers) == 2
        how(proc)
        _, err = proc.communicate(timeout=60)  # the workers' end closes the pipe
    finally:
        if proc.poll() is None:
            proc.kill()
    deadline = time.monotonic() + 30
    alive = workers
    while alive and time.monotonic() < deadline:
        time.sleep(0.2)
        alive = [w for w in workers if _running(w)]
    return proc, err, alive


def test_sigterm_stops_a_run_and_its_workers(tmp_path: Path) -> None:
    proc, err, alive = _stop_a_long_run(tmp_path, lambda p: p.send_signal(signal.SIGTERM))
    assert proc.returncode == 128 + signal.SIGTERM
    last = err.strip().splitlines()[-1]
    assert last.startswith("samuel: terminated") and "Traceback" not in err
    assert "samuel train --resume" in last or "nothing to keep yet" in last, last
    assert not alive


def test_ctrl_c_pressed_three_times_stops_a_pool_run_in_one_line(tmp_path: Path) -> None:
    """The second and third Ctrl-C come while the pool shuts down: held off there (they
    left it half closed, and its exit handler printed a KeyboardInterrupt traceback)."""
    def three_times(proc: subprocess.Popen) -> None:
        for _ in range(3):
            proc.send_signal(signal.SIGINT)
            time.sleep(0.15)

    proc, err, alive = _stop_a_long_run(tmp_path, three_times)
    assert proc.returncode == 130 and "Traceback" not in err, err
    last = err.strip().splitlines()[-1]
    assert last.startswith("samuel: interrupted: the run in ") and \
        f"samuel train --resume {tmp_path / 'run'} continues it" in last, last
    assert not alive


def test_sigkill_of_a_run_takes_its_pool_workers_with_it(tmp_path: Path) -> None:
    """SIGKILL runs no shutdown: the workers notice their parent is gone (they lived on,
    orphaned, and kept the run's stderr open, so this test's read never ended)."""
    proc, _, alive = _stop_a_long_run(tmp_path, lambda p: p.kill())
    assert proc.returncode == -signal.SIGKILL
    assert not alive


def _running(pid: str) -> bool:
    try:
        return "zombie" not in Path(f"/proc/{pid}/status").read_text().lower()
    except OSError:  # gone
        return False


class _KillingPool(PoolBackend):
    """A pool whose second generation's evaluation has one worker SIGKILLed from outside
    while it runs (the learner evaluates through ``imap``)."""

    def __init__(self) -> None:
        super().__init__(2)
        self.calls = 0
        self.killed = False

    def imap(self, fn, tasks):
        if fn is not generation_task:
            yield from super().imap(fn, tasks)
            return
        self.calls += 1
        if self.calls != 2:
            yield from super().imap(fn, tasks)
            return
        pids = self.worker_pids()

        def kill() -> None:
            time.sleep(0.05)
            os.kill(pids[0], signal.SIGKILL)
            self.killed = True

        killer = threading.Thread(target=kill)
        killer.start()
        try:
            yield from super().imap(fn, tasks)
        finally:
            killer.join()


def test_a_run_with_a_killed_pool_worker_ends_as_without(serial_result) -> None:
    backend = _KillingPool()
    try:
        assert _run(backend) == serial_result
        assert backend.killed and backend.restarts >= 1
    finally:
        backend.close()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def dask_cluster():
    """A real scheduler and two single-threaded workers on 127.0.0.1."""
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(HERE), *sys.path])}
    procs = [subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler",
                               "--host", "127.0.0.1", "--port", str(port),
                               "--dashboard-address", ":0"], env=env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    for _ in range(2):
        procs.append(subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker",
                                       address, "--nthreads", "1", "--nworkers", "1",
                                       "--host", "127.0.0.1", "--dashboard-address", ":0"],
                                      env=env, stdout=subprocess.DEVNULL,
                                      stderr=subprocess.DEVNULL))
    from dask.distributed import Client

    deadline = time.time() + 60
    client = None
    while time.time() < deadline:
        try:
            client = Client(address, timeout="2s")
            if len(client.scheduler_info()["workers"]) >= 2:
                break
            client.close()
            client = None
        except OSError:
            pass
        time.sleep(0.5)
    assert client is not None, "the Dask cluster did not come up"
    client.close()
    yield address
    for p in procs[::-1]:
        p.terminate()
    for p in procs:
        try:
            p.wait(10)
        except subprocess.TimeoutExpired:
            p.kill()


def test_dask_cluster_gives_the_serial_run(serial_result, dask_cluster) -> None:
    backend = DaskBackend(dask_cluster)
    try:
        assert backend.workers == 2
        assert _run(backend) == serial_result
    finally:
        backend.close()


def _dask_worker_pids(backend: DaskBackend) -> list[int]:
    return list(backend.client.run(os.getpid).values())


def test_dask_reruns_the_tasks_of_a_killed_worker(serial_result, dask_cluster) -> None:
    backend = DaskBackend(dask_cluster)
    calls = {"n": 0}
    real_imap = backend.imap

    def imap_and_kill(fn, tasks):  # the learner evaluates through imap
        if fn is not generation_task:
            yield from real_imap(fn, tasks)
            return
        calls["n"] += 1
        if calls["n"] != 2:
            yield from real_imap(fn, tasks)
            return
        victim = _dask_worker_pids(backend)[0]
        timer = threading.Timer(0.05, os.kill, (victim, signal.SIGKILL))
        timer.start()
        try:
            yield from real_imap(fn, tasks)
        finally:
            timer.join()

    backend.imap = imap_and_kill  # type: ignore[method-assign]
    try:
        assert _run(backend) == serial_result
    finally:
        backend.close()


def _distributed_level() -> int:
    import logging

    return logging.getLogger("distributed").getEffectiveLevel()


def test_local_cluster_backend(serial_result) -> None:
    import logging

    before = _distributed_level()
    backend = DaskBackend("local", workers=2)
    try:
        assert _run(backend) == serial_result
        # its workers' lines below errors (a task cancelled by Ctrl-C) stay off stderr
        levels = backend.client.run(_distributed_level)
        assert list(levels.values()) == [logging.ERROR] * 2, levels
        assert _distributed_level() == logging.ERROR
    finally:
        backend.close()
    assert _distributed_level() == before


def test_an_unreachable_scheduler_is_one_clear_error() -> None:
    from samuel.errors import SamuelError

    with pytest.raises(SamuelError, match="cannot reach the Dask scheduler"):
        DaskBackend(f"tcp://127.0.0.1:{_free_port()}", timeout="1s")


@pytest.fixture
def listener():
    """A server on 127.0.0.1 that takes every connection and says ``greeting`` (the
    ``said`` list) or nothing: its address."""
    said: list[bytes] = []
    server = socket.create_server(("127.0.0.1", 0))
    held: list[socket.socket] = []

    def serve() -> None:
        while True:
            try:
                conn, _ = server.accept()
            except OSError:  # closed: the test is over
                return
            held.append(conn)
            if said:
                conn.sendall(said[0])

    threading.Thread(target=serve, daemon=True).start()
    yield f"tcp://127.0.0.1:{server.getsockname()[1]}", said
    server.close()
    for conn in held:
        conn.close()


def test_a_silent_listener_is_no_scheduler_within_the_timeout(listener) -> None:
    """Something that takes the connection and says nothing held Dask's Client for ever
    (its timeout bounds the connection, not the handshake after it)."""
    from samuel.errors import SamuelError

    address, _ = listener
    with pytest.raises(SamuelError) as info:
        DaskBackend(address, timeout=1)
    assert str(info.value).startswith(f"no Dask scheduler answered at {address} within "
                                      f"1 s (something there took the connection")


def test_a_listener_of_another_protocol_is_no_scheduler(listener) -> None:
    from samuel.errors import SamuelError

    address, said = listener
    said.append(b"SSH-2.0-OpenSSH_9.6\r\n")  # read as a frame length: 2**61 bytes
    with pytest.raises(SamuelError) as info:
        DaskBackend(address, timeout=1)
    assert str(info.value) == (f"what answered at {address} is no Dask scheduler: it "
                               f"speaks another protocol")


def test_the_cli_says_a_silent_listener_is_no_scheduler(listener, monkeypatch, tmp_path,
                                                         capsys) -> None:
    from samuel.cli import main
    from samuel.run import backends

    monkeypatch.setattr(backends, "CONNECT_TIMEOUT", 1.0)
    address, _ = listener
    code = main(["train", "reach", "--generations", "1", "--scheduler", address,
                 "--out", str(tmp_path / "run"), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith(f"samuel: error: no Dask scheduler answered at "
                                        f"{address} within 1 s") and len(err.splitlines()) == 1
    assert not (tmp_path / "run" / "log.csv").exists()


@pytest.mark.parametrize("address", ["local", "tcp://10.0.0.1:8786", "10.0.0.1:8786",
                                     "ws://sched.example:8786", "tcp://[::1]:8786",
                                     "[fe80::1]:1"])
def test_scheduler_addresses_taken(address) -> None:
    from samuel.run.backends import check_scheduler

    check_scheduler(address)


@pytest.mark.parametrize("address, why", [
    ("ucx://10.0.0.1:8786", "ucx:// is not a protocol samuel connects to Dask with"),
    ("inproc://10.0.0.1/1/2", "inproc:// reaches only a scheduler inside this process"),
    ("://10.0.0.1:8786", "it has no protocol before ://"),
    ("tcp://", "it has no :PORT"),
    ("localhost", "it has no :PORT"),
    ("tcp://:8786", "it has no host"),
    ("10.0.0.1:notaport", "port 'notaport' is not a number in 1 .. 65535"),
    ("tcp://10.0.0.1:0", "port '0' is not"),
    ("tcp://10.0.0.1:65536", "port '65536' is not"),
    ("tcp://10.0.0.1:8786/", "port '8786/' is not"),
    ("::1:8786", "an IPv6 host goes in brackets"),
    ("tcp://[::1:8786", "an IPv6 host's ']' is missing"),
])
def test_scheduler_addresses_refused(capsys, address, why) -> None:
    """One line naming the address, why, and what is taken (Dask's tracebacks before);
    from the command line, exit 2 before anything starts."""
    from samuel.cli import main
    from samuel.errors import SamuelError
    from samuel.run.backends import SCHEDULER_FORMS

    with pytest.raises(SamuelError) as info:
        DaskBackend(address)
    assert str(info.value).startswith(f"Dask scheduler address {address!r}: {why}")
    assert str(info.value).endswith(f"; samuel takes {SCHEDULER_FORMS}")
    with pytest.raises(SystemExit) as exit_:
        main(["train", "reach", "--scheduler", address])
    err = capsys.readouterr().err
    assert exit_.value.code == 2 and err.startswith(
        f"samuel: error: argument --scheduler: Dask scheduler address {address!r}: {why}")
    assert len(err.splitlines()) == 1 and "Traceback" not in err


def test_tls_needs_certificates_from_dasks_configuration(tmp_path) -> None:
    """tls:// and wss:// were a TypeError from Dask without certificates; samuel passes
    none of its own, so Dask's configuration must have them."""
    import shutil

    import dask

    from samuel.errors import SamuelError
    from samuel.run.backends import check_scheduler

    for scheme in ("tls", "wss"):
        with pytest.raises(SamuelError, match=f"'{scheme}://10.0.0.1:8786': {scheme}:// "
                                              f"needs certificates, which samuel takes "
                                              f"from Dask's configuration, and it has none"):
            check_scheduler(f"{scheme}://10.0.0.1:8786")
    gone = str(tmp_path / "gone.pem")
    with dask.config.set({"distributed.comm.tls.ca-file": gone,
                          "distributed.comm.tls.client.cert": gone}):
        with pytest.raises(SamuelError, match="tls:// takes Dask's TLS settings, which do "
                                              "not load"):
            check_scheduler("tls://10.0.0.1:8786")
    if shutil.which("openssl") is None:
        pytest.skip("no openssl to make a certificate with")
    cert, key = tmp_path / "cert.pem", tmp_path / "key.pem"
    subprocess.run(["openssl", "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-days",
                    "1", "-subj", "/CN=samuel-test", "-keyout", str(key), "-out",
                    str(cert)], check=True, capture_output=True)
    with dask.config.set({"distributed.comm.tls.ca-file": str(cert),
                          "distributed.comm.tls.client.cert": str(cert),
                          "distributed.comm.tls.client.key": str(key)}):
        check_scheduler("tls://10.0.0.1:8786")  # taken: Dask has what it needs
        with pytest.raises(SamuelError, match="no :PORT"):
            check_scheduler("tls://10.0.0.1")


def test_dask_log_lines_stay_off_stderr_while_a_backend_is_open(dask_cluster, caplog) -> None:
    """Distributed's warnings (a cancelled task, keys gathered again) went to stderr
    between samuel's lines; its errors still show, and the levels come back on close.
    (Under pytest distributed's records go to the root logger's capture, not stderr.)"""
    import logging

    client_log = logging.getLogger("distributed.client")
    before = (_distributed_level(), client_log.level)
    backend = DaskBackend(dask_cluster)
    try:
        client_log.warning("Couldn't gather 1 keys, rescheduling (samuel test)")
        logging.getLogger("distributed.worker").info("a note (samuel test)")
        logging.getLogger("distributed.core").error("an error (samuel test)")
    finally:
        backend.close()
    said = [r.getMessage() for r in caplog.records if "(samuel test)" in r.getMessage()]
    assert said == ["an error (samuel test)"]
    assert (_distributed_level(), client_log.level) == before


def test_dask_logging_set_by_the_user_is_left_alone(dask_cluster) -> None:
    import logging

    import dask

    with dask.config.set({"logging": {"distributed": "info"}}):
        backend = DaskBackend(dask_cluster)
        try:
            assert _distributed_level() < logging.ERROR
        finally:
            backend.close()


def test_workers_with_a_running_scheduler_are_said_to_be_ignored(dask_cluster, tmp_path,
                                                                 capsys) -> None:
    """--workers N sizes a LocalCluster; a running scheduler's own workers do the work,
    so N is ignored, and said (not refused: scripts pass --workers whatever the backend)."""
    from samuel.cli import main

    small = ["--generations", "1", "--population", "6", "--episodes", "2", "--quiet"]
    assert main(["train", "reach", *small, "--workers", "3", "--scheduler", dask_cluster,
                 "--out", str(tmp_path / "run")]) == 0
    assert capsys.readouterr().err == (f"samuel: note: --workers 3 is ignored: the workers "
                                       f"of the Dask scheduler at {dask_cluster} do the "
                                       f"evaluations\n")
    assert main(["train", "--resume", str(tmp_path / "run"), "--generations", "2",
                 "--quiet"]) == 0  # the run's own workers = 3: said when it began
    assert capsys.readouterr().err == ""


def test_workers_from_a_config_file_are_said_as_such(capsys) -> None:
    from samuel.cli import _note_workers

    class Running:
        name, scheduler = "dask", "tcp://10.0.0.1:8786"

    _note_workers(Running(), 4, "workers = 4 in run.toml")
    assert capsys.readouterr().err == ("samuel: note: workers = 4 in run.toml is ignored: "
                                       "the workers of the Dask scheduler at "
                                       "tcp://10.0.0.1:8786 do the evaluations\n")
    Running.scheduler = "local"  # a LocalCluster of that many workers
    _note_workers(Running(), 4)
    _note_workers(SerialBackend(), 4)
    assert capsys.readouterr().err == ""


class _Failing:
    """A Dask future whose result raises ``err``."""

    def __init__(self, err: BaseException) -> None:
        self.err = err

    def result(self):
        raise self.err

    def done(self) -> bool:
        return True


def test_what_the_dask_cluster_raises_is_one_line() -> None:
    """A worker that cannot import the domain's module, workers that keep dying, a
    scheduler gone: one line each (tracebacks before), the run's own errors unchanged."""
    import asyncio

    from distributed import KilledWorker
    from distributed.comm.core import CommClosedError

    from samuel.errors import DomainError, DomainImportError, SamuelError
    from samuel.run.backends import _DaskResults

    def said(err: BaseException) -> BaseException:
        with pytest.raises(BaseException) as info:
            list(_DaskResults(None, [_Failing(err)], "tcp://10.0.0.1:8786"))
        return info.value

    missing = ModuleNotFoundError("No module named 'mydocking'", name="mydocking")
    got = said(missing)
    assert type(got) is SamuelError
    assert str(got).startswith("a Dask worker cannot import module 'mydocking': the "
                               "workers need the domain's (or environment's) module too")
    got = said(KilledWorker("task-1", "tcp://10.0.0.2:4000", 3))
    assert isinstance(got, EvaluationError) and "Dask workers kept dying" in str(got)
    for gone in (CommClosedError("in <TCP (closed)>: Stream is closed"),
                 asyncio.CancelledError(), OSError("connection reset")):
        got = said(gone)
        assert isinstance(got, EvaluationError), gone
        assert str(got).startswith("the Dask scheduler at tcp://10.0.0.1:8786 went away")
        assert str(got).endswith("--resume continues") and "\n" not in str(got)
    got = said(DomainImportError("gym:m:E-v0: cannot import module 'm' "
                                 "(ModuleNotFoundError: No module named 'm')"))
    assert type(got) is DomainImportError
    assert str(got).startswith("a Dask worker: gym:m:E-v0: ")
    assert str(got).endswith("(the workers need the module too: install it where they "
                             "run, or start them with it on PYTHONPATH)")
    own = DomainError("reach: payoff nan is outside")
    assert said(own) is own  # a task's own error goes through as it is
    worded = DomainError("plugin: cannot import module 'x' (its own words)")
    assert said(worded) is worded  # known by its class, not its words
    assert type(said(ZeroDivisionError("x"))) is ZeroDivisionError
    assert type(said(KeyboardInterrupt())) is KeyboardInterrupt


def test_a_world_model_error_names_plan_and_episode_seed(fail_on_episode) -> None:
    """An exception inside evaluation stops the run with plan, episode seed and error."""
    d = domains.make("reach")
    s = LearnSettings(**SETTINGS)
    bad = fail_on_episode(s, 3, 2, "division by zero in world_step")
    learner = Learner(d, s, initial_population(d, s))
    with pytest.raises(EvaluationError) as info:
        learner.step()
    assert str(info.value) == (f"plan 3, episode seed {bad}: ZeroDivisionError: "
                               "division by zero in world_step")
    assert learner.generation == 0  # nothing of the failed generation was kept


def test_a_generation_that_fails_part_way_stops_the_learner(fail_on_episode) -> None:
    """Plans adopt their statistics as their task comes back: after a later task fails,
    the learner refuses to go on rather than evaluate half-updated plans again."""
    from samuel.errors import SamuelError

    d = domains.make("reach")
    s = LearnSettings(**SETTINGS)
    fail_on_episode(s, 9, 0, "boom")  # plan 9, in a late task
    backend = SerialBackend()
    backend.workers = 2  # several tasks, taken in order
    learner = Learner(d, s, initial_population(d, s), backend=backend)
    with pytest.raises(EvaluationError, match="plan 9"):
        learner.step()
    with pytest.raises(SamuelError, match="failed part-way"):
        learner.step()


def test_adopting_copies_a_rule_object_another_plan_adopted() -> None:
    """Plans of a pickled generation may share rule objects: each adopts its own."""
    import numpy as np

    from samuel.lang.rule import ControlStats, Members, Plan, Rule
    from samuel.learn.worker import Evaluated

    d = domains.make("reach")
    control = d.controls[0].name
    shared = Rule({}, {control: Members((0,))}, {control: ControlStats()}, id=5)
    a, b = Plan([shared]), Plan([shared])
    row = lambda m: np.array([[[m, 0.0, m, 1, 1, 1]]])  # noqa: E731
    seen: set[int] = set()
    Evaluated(row(0.2), 0.0, 0.0, [], [0]).adopt(a, d.controls, seen)
    Evaluated(row(0.7), 0.0, 0.0, [], [0]).adopt(b, d.controls, seen)
    assert a.rules[0] is shared and b.rules[0] is not shared
    assert (a.rules[0].stats[control].mean, b.rules[0].stats[control].mean) == (0.2, 0.7)
    assert b.rules[0].id == 5 and b.rules[0].body is shared.body
    copied = b.rules[0].stats[control]
    assert copied.values() == (0.7, 0.0, 0.7, 1, 1, 1) and type(copied.matched) is int


def test_a_run_that_moves_from_a_pool_to_this_process_ends_as_the_serial_run(
        serial_result) -> None:
    """After pooled generations plans may share rule objects; evaluating them here
    (in place) first gives each plan its own."""
    d = domains.make("reach")
    s = LearnSettings(**SETTINGS)
    backend = PoolBackend(2)
    try:
        learner = Learner(d, s, initial_population(d, s), backend=backend)
        for _ in range(2):
            learner.step()
    finally:
        backend.close()
    learner.backend = None
    best = learner.run()
    assert ([format_plan(best)] + [format_plan(p) for p in learner.population],
            learner.history) == serial_result


def test_imap_gives_the_results_of_map_in_order() -> None:
    backend = PoolBackend(2)
    try:
        tasks = [(k, None) for k in range(23)]
        it = backend.imap(_square_or_die, tasks)
        assert next(it) == 0  # the first result before the rest are asked for
        assert [0, *it] == backend.map(_square_or_die, tasks) == [k * k for k in range(23)]
    finally:
        backend.close()


class _Watch:
    """An observer noting, each generation, whether the next one was already submitted;
    ``read_only`` says what it promises (at ``replace_at`` it breaks the promise)."""

    def __init__(self, replace_at: int | None = None, read_only: bool = True) -> None:
        self.submitted: list[bool] = []
        self.replace_at = replace_at
        self.read_only = read_only

    def on_generation(self, learner, record) -> None:
        self.submitted.append(learner._prefetched is not None)
        if record["generation"] == self.replace_at:  # the plans in another order
            learner.population = learner.population[::-1]


def _watched_run(backend, watch: _Watch) -> tuple[list[str], list[dict]]:
    d = domains.make("reach")
    s = LearnSettings(**SETTINGS)
    learner = Learner(d, s, initial_population(d, s), backend=backend, observers=[watch])
    best = learner.run()
    assert learner._prefetched is None
    return [format_plan(best)] + [format_plan(p) for p in learner.population], learner.history


def test_a_pooled_run_submits_each_generation_before_its_observers_run(serial_result):
    """With read-only observers, ``run`` hands the next generation to the workers
    before the observers (the checkpoint) run; the results are the serial run's. An
    observer that does not say it is read-only gets no prefetch, and one that changes
    the population anyway gets that population evaluated, not the one submitted."""
    backend = PoolBackend(2)
    none = [False] * (SETTINGS["generations"] + 1)
    try:
        watch = _Watch()
        assert _watched_run(backend, watch) == serial_result
        assert watch.submitted == [True] * SETTINGS["generations"] + [False]
        here = _Watch(replace_at=1)
        reordered = _watched_run(None, here)
        assert reordered != serial_result  # plans are keyed by their place
        assert here.submitted == none  # evaluated in place: nothing to submit ahead
        for promise, submitted in ((False, none), (True, watch.submitted)):
            changer = _Watch(replace_at=1, read_only=promise)
            assert _watched_run(backend, changer) == reordered
            assert changer.submitted == submitted
    finally:
        backend.close()


class _FailsOnce(_CopyingBackend):
    """Copies tasks like a pool, and says so; its second ``imap`` (the first one
    submitted ahead) fails, as pickling a plan or a broken cluster could."""

    pickles_tasks = True

    def __init__(self) -> None:
        self.calls = 0

    def imap(self, fn, tasks):
        self.calls += 1
        if self.calls == 2:
            raise RuntimeError("cannot submit now")
        return iter(self.map(fn, tasks))


def test_a_generation_that_cannot_be_submitted_ahead_is_submitted_in_its_turn(
        serial_result) -> None:
    backend, watch = _FailsOnce(), _Watch()
    assert _watched_run(backend, watch) == serial_result
    assert watch.submitted == [False] + [True] * (SETTINGS["generations"] - 1) + [False]


def test_a_training_run_with_its_files_submits_ahead(tmp_path: Path) -> None:
    """The log, checkpoint and progress observers of ``samuel train`` are read-only, so
    the workers get each generation while the files of the one before are written."""
    from samuel.run.progress import make_progress
    from samuel.run.train import train

    d = domains.make("reach")
    backend = PoolBackend(2)
    watch = _Watch()
    try:
        with make_progress(True) as progress:
            train(d, LearnSettings(**SETTINGS), out=tmp_path, backend=backend,
                  observers=(progress, watch))
    finally:
        backend.close()
    assert watch.submitted == [True] * SETTINGS["generations"] + [False]
    assert (tmp_path / "checkpoint.json").exists() and (tmp_path / "log.csv").exists()


def _sleep_then_square(value: int) -> int:
    time.sleep(0.2)
    return value * value


def test_closing_imap_cancels_the_tasks_not_started() -> None:
    backend = PoolBackend(2)
    try:
        it = backend.imap(_sleep_then_square, range(40))
        futures = list(it.futures.values())  # 8 chunks of 5
        it.close()  # never iterated: a prefetched generation that was not wanted
        # only what the pool had already passed to its workers (2 + 1 chunks) still runs
        assert sum(f.cancelled() for f in futures) >= len(futures) - 3
        assert backend.map(_square_or_die, [(3, None)]) == [9]
        with pytest.raises(StopIteration):
            next(it)
    finally:
        backend.close()


def test_terminate_kills_the_running_tasks_and_the_backend_starts_again() -> None:
    """``terminate`` (reproduce's stop) does not wait for the tasks running or queued to
    the workers, as ``close`` does: the workers are gone when it returns."""
    backend = PoolBackend(2)
    try:
        it = backend.imap(time.sleep, [600] * 6)  # hours, were they waited for
        pids = backend.worker_pids()
        assert len(pids) == 2
        backend.terminate()
        assert not [p for p in pids if _running(str(p))]
        it.close()
        assert backend.map(_square_or_die, [(3, None)]) == [9]  # a new pool
    finally:
        backend.close()


def test_a_backend_with_only_map_gives_the_same_run(serial_result) -> None:
    class MapOnly:
        workers = 2

        def map(self, fn, tasks):
            return [fn(t) for t in tasks]

    assert _run(MapOnly()) == serial_result


@settings(max_examples=200, deadline=None)
@given(st.lists(st.integers(1, 300), min_size=1, max_size=120), st.integers(1, 16),
       st.sampled_from([1.0, 2.0, 3.0]))
def test_balanced_bounds_cut_the_plans_into_contiguous_nonempty_runs(costs, pieces, taper):
    from samuel.learn.loop import balanced_bounds

    bounds = balanced_bounds(costs, pieces, taper)
    assert bounds[0] == 0 and bounds[-1] == len(costs)
    assert len(bounds) - 1 == min(pieces, len(costs))
    assert all(a < b for a, b in zip(bounds, bounds[1:], strict=False))
    if pieces == 2 and len(costs) >= 2 and taper == 1.0:  # halves within two plans' cost
        cut = bounds[1]
        assert abs(sum(costs[:cut]) - sum(costs[cut:])) <= 2 * max(costs)


def test_tapered_bounds_shrink_towards_the_last_run() -> None:
    from samuel.learn.loop import balanced_bounds

    sizes = lambda b: [y - x for x, y in zip(b, b[1:], strict=False)]  # noqa: E731
    assert sizes(balanced_bounds([1] * 100, 8)) == [13, 12, 13, 12, 13, 12, 13, 12]
    tapered = sizes(balanced_bounds([1] * 100, 8, 3.0))
    assert tapered == sorted(tapered, reverse=True) and tapered[0] >= 2.5 * tapered[-1]
    assert sum(tapered) == 100


def _gc_threshold(_task) -> int:
    import gc

    return gc.get_threshold()[0]


def test_pool_workers_keep_few_garbage_collections() -> None:
    from samuel.learn.allocation import THRESHOLD

    backend = PoolBackend(2)
    try:
        assert backend.map(_gc_threshold, range(4)) == [THRESHOLD] * 4
    finally:
        backend.close()


class _RecordingBackend:
    """Two 'workers' that run tasks here and remember how many plans each task had."""

    workers = 2

    def map(self, fn, tasks):
        tasks = list(tasks)
        self.sizes = [len(t[1]) for t in tasks]
        return [fn(t) for t in tasks]


@pytest.mark.parametrize("name", ["reach", "gym:CartPole-v1"])
def test_tasks_taper_only_when_workers_take_several(name: str) -> None:
    d = domains.make(name)
    s = LearnSettings(population=24, episodes=2, generations=1, test_episodes=0, seed=1)
    backend = _RecordingBackend()
    Learner(d, s, initial_population(d, s), backend=backend).step()
    if getattr(d, "episode_loop", "compiled") == "python":
        assert backend.sizes == [12, 12]  # one task per worker: equal halves
    else:
        assert len(backend.sizes) == 8 and backend.sizes[0] > backend.sizes[-1]


def test_make_backend_refuses_absurd_worker_counts():
    from samuel.errors import SamuelError
    from samuel.run.backends import MAX_WORKERS, make_backend

    for n in (0, MAX_WORKERS + 1):
        with pytest.raises(SamuelError, match="out of range"):
            make_backend(n)


def test_a_cancelled_future_in_the_pools_manager_thread_is_not_a_traceback(monkeypatch,
                                                                          capsys):
    """The race of a group-wide SIGTERM in a run's first second (gh-107219, CPython 3.11):
    the pool's manager thread dies of InvalidStateError. Nothing else is hidden."""
    import threading
    from concurrent.futures import InvalidStateError

    from samuel.run import backends

    heard = []
    monkeypatch.setattr(threading, "excepthook", lambda args: heard.append(args.exc_type))
    backends._quiet_cancelled_futures()
    backends._quiet_cancelled_futures()  # once is enough: not wrapped twice

    class _ExecutorManagerThread(threading.Thread):
        def run(self):
            raise InvalidStateError("CANCELLED: <Future>")

    class Other(threading.Thread):
        def run(self):
            raise InvalidStateError("CANCELLED: <Future>")

    for kind in (_ExecutorManagerThread, Other):
        t = kind()
        t.start()
        t.join()
    t = _ExecutorManagerThread(target=None)
    t.run = lambda: (_ for _ in ()).throw(ValueError("another fault"))
    t.start()
    t.join()
    assert heard == [InvalidStateError, ValueError]


def test_workers_that_die_under_a_script_hint_at_the_main_guard(monkeypatch, tmp_path):
    import sys
    import types

    from samuel.run import backends

    learn = tmp_path / "learn.py"
    learn.write_text("from samuel.learn.loop import Learner\n")
    script = types.ModuleType("__main__")
    script.__file__ = str(learn)
    script.__spec__ = None  # python learn.py
    monkeypatch.setitem(sys.modules, "__main__", script)
    assert backends._script_hint() == (' (if learn.py starts the run at its top level, put '
                                       'that under if __name__ == "__main__": each worker '
                                       'imports the script)')
    learn.write_text("if __name__ == '__main__':\n    pass\n")  # guarded: another cause
    assert backends._script_hint() == ""
    script.__file__ = str(tmp_path / "gone.py")  # unreadable: the hint, as a guess
    assert backends._script_hint().startswith(" (if gone.py starts the run")
    script.__spec__ = object()  # python -m pkg: nothing to say
    assert backends._script_hint() == ""
    del script.__file__  # an interactive session
    script.__spec__ = None
    assert backends._script_hint() == ""


def test_a_threads_run_resumes_on_dask_when_a_scheduler_is_given(tmp_path, capsys) -> None:
    """The run's own backend gives way to --scheduler (threads takes none): it was
    refused with a flag the user never gave."""
    from samuel.cli import main

    out = tmp_path / "run"
    small = ["--population", "6", "--episodes", "2", "--quiet"]
    assert main(["train", "reach", "--generations", "1", "--workers", "2", "--backend",
                 "threads", "--out", str(out), *small]) == 0
    assert main(["train", "--resume", str(out), "--generations", "2", "--scheduler",
                 "local", "--workers", "1", "--quiet"]) == 0, capsys.readouterr().err
    again = tmp_path / "again"  # the same, extended serially
    assert main(["train", "reach", "--generations", "1", "--workers", "1", "--out",
                 str(again), *small]) == 0
    assert main(["train", "--resume", str(again), "--generations", "2", "--quiet"]) == 0
    assert (out / "log.csv").read_text() == (again / "log.csv").read_text()
    assert (out / "best.plan").read_text() == (again / "best.plan").read_text()


def test_a_scheduler_without_workers_is_said(capsys) -> None:
    from samuel.cli import _note_idle

    class Idle:
        name, scheduler = "dask", "tcp://10.0.0.1:8786"

        def workers_now(self) -> int:
            return 0

    _note_idle(Idle())
    assert capsys.readouterr().err == ("samuel: note: the Dask scheduler at "
                                       "tcp://10.0.0.1:8786 has no workers yet: the run "
                                       "waits until one joins\n")
    _note_idle(SerialBackend())
    assert capsys.readouterr().err == ""
