"""The thread backend: tasks take turns at Python, run the compiled loop side by side, and
give the serial run, bit for bit."""

from __future__ import annotations

import threading
import time

import pytest

from samuel import domains
from samuel.cps.turns import TURN, compiled_section, python_turn
from samuel.errors import EvaluationError, SamuelError
from samuel.lang.format import format_plan
from samuel.learn.loop import Learner, initial_population
from samuel.learn.settings import LearnSettings
from samuel.run.backends import (
    PoolBackend,
    SerialBackend,
    ThreadBackend,
    make_backend,
)

SETTINGS = dict(population=12, episodes=5, generations=4, test_interval=2, test_episodes=20,
                seed=11)


def _run(domain: str, backend) -> tuple[list[str], list[dict]]:
    d = domains.make(domain)
    s = LearnSettings(**SETTINGS)
    learner = Learner(d, s, initial_population(d, s), backend=backend)
    best = learner.run()
    return [format_plan(best)] + [format_plan(p) for p in learner.population], learner.history


@pytest.mark.parametrize("domain", ["reach", "auv"])
@pytest.mark.parametrize("workers", [1, 2, 3])
def test_threads_give_the_serial_run(domain: str, workers: int) -> None:
    backend = ThreadBackend(workers)
    try:
        assert _run(domain, backend) == _run(domain, SerialBackend())
    finally:
        backend.close()


def test_a_task_holds_the_turn_except_in_compiled_code() -> None:
    """While a task holds the turn no other task gets it; inside ``compiled_section``
    another task does, and the first takes it back on leaving."""
    inside = threading.Event()
    other_ran = threading.Event()
    got: list[bool] = []

    def first() -> None:
        with python_turn():
            got.append(TURN.acquire(timeout=0.2))  # never: this thread holds it
            with compiled_section():
                inside.set()
                other_ran.wait(5)
            got.append(TURN.locked())  # held again, by this thread

    def second() -> None:
        inside.wait(5)
        with python_turn():
            other_ran.set()

    threads = [threading.Thread(target=first), threading.Thread(target=second)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(10)
    assert other_ran.is_set() and got == [False, True]
    assert not TURN.locked()


def test_compiled_section_outside_a_turn_does_nothing() -> None:
    with compiled_section():
        assert not TURN.locked()
    assert not TURN.locked()


def test_an_error_in_a_threaded_task_names_plan_and_seed(fail_on_episode) -> None:
    s = LearnSettings(**SETTINGS)
    bad = fail_on_episode(s, 9, 1, "boom")
    d = domains.make("reach")
    backend = ThreadBackend(2)
    try:
        learner = Learner(d, s, initial_population(d, s), backend=backend)
        with pytest.raises(EvaluationError) as info:
            learner.step()
        assert str(info.value) == f"plan 9, episode seed {bad}: ZeroDivisionError: boom"
        assert not TURN.locked()
        with pytest.raises(SamuelError, match="failed part-way"):
            learner.step()
    finally:
        backend.close()


def _sleep_then_square(value: int) -> int:
    time.sleep(0.05)
    return value * value


def test_closing_thread_results_cancels_the_rest_and_waits_for_the_running() -> None:
    backend = ThreadBackend(2)
    try:
        it = backend.imap(_sleep_then_square, range(20))
        assert next(it) == 0
        it.close()
        futures = it._futures
        assert all(f.done() for f in futures)  # none still running after close
        assert sum(f.cancelled() for f in futures) >= 15
        assert backend.map(_sleep_then_square, [3, 4]) == [9, 16]
    finally:
        backend.close()


def test_make_backend_chooses_by_name() -> None:
    for workers, name, kind in ((1, "threads", SerialBackend), (2, "threads", ThreadBackend),
                                (2, "pool", PoolBackend), (2, None, PoolBackend)):
        backend = make_backend(workers, backend=name)
        try:
            assert type(backend) is kind
        finally:
            backend.close()
    with pytest.raises(SamuelError, match="unknown backend 'thread'"):
        make_backend(2, backend="thread")
    with pytest.raises(SamuelError, match="takes no --scheduler"):
        make_backend(2, "local", "threads")


class _Watch:
    """A read-only observer noting whether the next generation was submitted ahead; it
    may test the best plan through the learner's backend, or stop the run."""

    read_only = True

    def __init__(self, test: bool = False, stop_at: int | None = None) -> None:
        self.submitted: list[bool] = []
        self.seen: list[list[str]] = []
        self.test, self.stop_at = test, stop_at

    def on_generation(self, learner, record) -> None:
        self.submitted.append(learner._prefetched is not None)
        time.sleep(0.1)  # a slow disk: the tasks submitted ahead get the time to run
        self.seen.append([format_plan(p) for p in learner.population])
        if self.test:  # the threads wait at the gate: this runs in the caller's thread
            record["watch"] = learner.test_plan(learner.population[0], 7).fitness()
        if record["generation"] == self.stop_at:
            raise KeyboardInterrupt


def _watched(backend, watch: _Watch) -> Learner:
    d = domains.make("reach")
    s = LearnSettings(**SETTINGS)
    return Learner(d, s, initial_population(d, s), backend=backend, observers=[watch])


def _state(learner: Learner) -> tuple[list[str], list[dict]]:
    return [format_plan(p) for p in learner.population], learner.history


def test_threads_run_the_next_generation_while_the_observers_read_the_plans() -> None:
    """The observers of a threaded run see the plans as the serial run's do (nothing is
    written into them until the generation is asked for), and an observer may evaluate
    through the backend meanwhile."""
    backend = ThreadBackend(2)
    try:
        for test in (False, True):
            here, watch = _Watch(test), _Watch(test)
            serial, threaded = _watched(None, here), _watched(backend, watch)
            serial.run()
            threaded.run()
            assert watch.submitted == [True] * SETTINGS["generations"] + [False]
            assert watch.seen == here.seen  # the plans as they were, statistics and all
            assert _state(threaded) == _state(serial)
    finally:
        backend.close()


def test_a_run_stopped_in_its_observers_discards_the_generation_ahead_unwritten() -> None:
    backend = ThreadBackend(2)
    try:
        serial, threaded = _watched(None, _Watch(stop_at=1)), _watched(backend, _Watch(stop_at=1))
        for learner in (serial, threaded):
            with pytest.raises(KeyboardInterrupt):
                learner.run()
        assert threaded._prefetched is None and not TURN.locked()
        assert _state(threaded) == _state(serial)  # the discarded tasks wrote nothing
        for learner in (serial, threaded):
            learner.observers = []
            learner.run()
        assert _state(threaded) == _state(serial)
    finally:
        backend.close()


def test_a_threaded_training_run_writes_the_serial_runs_files(tmp_path) -> None:
    from samuel.run.progress import make_progress
    from samuel.run.train import train

    outs = {}
    for name, backend in (("serial", SerialBackend()), ("threads", ThreadBackend(2))):
        outs[name] = tmp_path / name
        try:
            with make_progress(True) as progress:
                train(domains.make("reach"), LearnSettings(**SETTINGS), out=outs[name],
                      backend=backend, observers=(progress,))
        finally:
            backend.close()
    for f in ("checkpoint.json", "log.csv", "best.plan"):
        assert (outs["threads"] / f).read_bytes() == (outs["serial"] / f).read_bytes()


def test_threads_give_the_serial_run_of_a_gymnasium_domain() -> None:
    """Its episodes step in Python, under the turn: no faster, the same run (a task
    submitted ahead waits for the observers before it steps anything)."""
    d = domains.make("gym:CartPole-v1")
    s = LearnSettings(population=6, episodes=3, generations=3, test_interval=3,
                      test_episodes=5, seed=4)
    runs = []
    backend = ThreadBackend(2)
    try:
        for b in (None, backend):
            watch = _Watch()
            learner = Learner(d, s, initial_population(d, s), backend=b, observers=[watch])
            learner.run()
            runs.append((learner.history, [format_plan(p, d) for p in learner.population],
                         watch.seen))
    finally:
        backend.close()
    assert runs[0] == runs[1]


def test_threads_step_a_python_domain_in_one_task() -> None:
    """Python runs one thread at a time: one task steps every plan's episodes together
    (two took twice as long as one on CartPole); a compiled domain still gets eight."""
    class Recording:
        workers = 2
        runs_beside = True

        def __init__(self) -> None:
            self.sizes: list[int] = []

        def map(self, fn, tasks):
            tasks = list(tasks)
            self.sizes += [len(t[1]) for t in tasks]
            return [fn(t) for t in tasks]

    s = LearnSettings(population=24, episodes=2, generations=1, test_episodes=0, seed=1)
    for name, sizes in (("gym:CartPole-v1", 1), ("reach", 8)):
        d = domains.make(name)
        backend = Recording()
        Learner(d, s, initial_population(d, s), backend=backend).step()
        assert len(backend.sizes) == sizes and sum(backend.sizes) == 24


def _toy_steps(task):
    """A task in steps: its compiled 'loop' squares the value, or raises; the task
    catches the loop's error (thrown back in) and says so."""
    value, fail = task
    box: list[int] = []

    def loop() -> None:
        time.sleep(0.01)
        if fail:
            raise ValueError(f"loop {value}")
        box.append(value * value)

    try:
        yield loop
    except ValueError as err:
        return f"caught {err}"
    yield loop  # a second loop: several per task
    return box[0] + box[1]


def _toy(task):
    from samuel.cps.evaluate import drive

    return drive(_toy_steps(task))


_toy.steps = _toy_steps


def test_tasks_in_steps_give_the_results_run_here_in_order() -> None:
    tasks = [(k, k % 4 == 3) for k in range(11)]
    here = [_toy(t) for t in tasks]
    assert here[3] == "caught loop 3" and here[2] == 8
    backend = ThreadBackend(2)
    try:
        assert backend.map(_toy, tasks) == here
        it = backend.imap(_toy, tasks)
        assert next(it) == 0
        it.close()  # the tasks not started are cancelled; none is left running
        assert all(f.done() for f in it._futures)
        assert all(f.cancelled() or f.result() == r
                   for f, r in zip(it._futures, here, strict=True))
        assert not TURN.locked()
    finally:
        backend.close()


def test_closing_cancels_tasks_in_steps_not_started_without_hanging() -> None:
    """Results closed while a task's Python runs and others wait to start: those are
    cancelled, and waiting for every future ends (a cancelled Future of no executor is
    only done for ``wait`` once notified)."""
    entered, release = threading.Event(), threading.Event()

    def slow_steps(task):
        if task == 0:
            entered.set()
            release.wait(10)  # the first task's Python, before its loop
        yield lambda: None
        return task

    def slow(task):
        raise AssertionError("runs in steps")

    slow.steps = slow_steps
    backend = ThreadBackend(1)
    try:
        it = backend.imap(slow, range(5))
        assert entered.wait(5)  # the one lane is inside task 0; tasks 1 to 4 wait to start
        closer = threading.Thread(target=it.close, daemon=True)
        closer.start()
        threading.Timer(0.2, release.set).start()
        closer.join(5)
        assert not closer.is_alive(), "closing the results hung"
        assert [f.cancelled() for f in it._futures] == [False, True, True, True, True]
        assert it._futures[0].result() == 0
        assert not TURN.locked()
    finally:
        release.set()
        backend.close()


def test_a_step_that_raises_is_raised_where_its_result_is_asked_for() -> None:
    def bad_steps(task):
        yield lambda: None
        raise RuntimeError(f"task {task}")

    def bad(task):
        raise AssertionError("runs in steps")

    bad.steps = bad_steps
    backend = ThreadBackend(2)
    try:
        with pytest.raises(RuntimeError, match="task 0"):
            backend.map(bad, range(4))
        assert not TURN.locked()
        assert backend.map(_toy, [(2, False)]) == [8]
    finally:
        backend.close()
