"""Fixtures shared by several test files (the backends' and the bench scripts')."""

from __future__ import annotations

import importlib.util
import signal
from collections.abc import Callable
from pathlib import Path
from types import ModuleType

import pytest

from samuel.learn.settings import LearnSettings


def pytest_configure(config) -> None:
    """Ctrl-C as a terminal gives it: a shell starts a background job (``.ci/run &``) with
    SIGINT ignored, which its children inherit, and then the tests that press Ctrl-C on a
    ``samuel`` subprocess would find it ignoring them. A Python handler here is reset to
    the default in each child, which then takes Ctrl-C as KeyboardInterrupt."""
    if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)


@pytest.fixture
def fail_on_episode(monkeypatch) -> Callable[[LearnSettings, int, int, str], int]:
    """``fail(settings, plan, episode, message)``: make evaluation raise
    ZeroDivisionError(message) whenever it meets the seed of generation 0's ``episode`` of
    ``plan`` under ``settings``; returns that seed."""
    import samuel.learn.worker as worker
    from samuel.cps.rng import episode_seeds

    def fail(s: LearnSettings, plan: int, episode: int, message: str) -> int:
        bad = int(episode_seeds(s.seed, 0, plan, s.episodes)[episode])
        real = worker.evaluate_steps

        def failing(domain, plans, seeds, **kw):
            if bad in {int(x) for x in seeds.ravel()}:
                raise ZeroDivisionError(message)
            return (yield from real(domain, plans, seeds, **kw))

        monkeypatch.setattr(worker, "evaluate_steps", failing)
        return bad

    return fail


@pytest.fixture
def bench_script() -> Callable[[str], ModuleType]:
    """``bench_script("paired_runs")``: a script of ``bench/`` (not a package) as a module."""
    def load(name: str) -> ModuleType:
        path = Path(__file__).resolve().parents[1] / "bench" / f"{name}.py"
        spec = importlib.util.spec_from_file_location(name, path)
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        return mod
    return load
