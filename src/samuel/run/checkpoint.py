"""Checkpoints: the whole state of a learning run in one JSON file, to resume it exactly.

A ``Learner`` holds no generator state (every random draw is keyed by seed, generation and
purpose), so its state is: population (with statistics), generation, baseline, next_id,
history, best plan, best_test and best_score (optional: a checkpoint without it is from
before validation, whose best_score was best_test), plus the settings and the domain
(name and options).
``Checkpointer`` is an observer that saves it at the end of every generation, atomically
(temporary file, fsync, ``os.replace``), so a killed run leaves the last complete state.

Format (``FORMAT``, ``VERSION``): a JSON object ::

    {"format": "samuel-checkpoint", "version": 1,
     "domain": "reach", "options": {"size": 9, ...},
     "settings": {... LearnSettings.to_dict() ...},
     "generation": 7, "baseline": 0.31, "next_id": 42,
     "history": [{"generation": 0, "best_payoff": ..., ...}, ...],
     "best_test": [0.8, 0.71], "best_score": [0.77, 0.7], "best_plan": "RULE 3 ...",
     "population": ["RULE 1 born 0\\nIF\\nTHEN move is ANY\\nSTATS ...\\n", ...],
     "source_digest": "9f2c..."}

``source_digest`` (optional) is the domain's ``Domain.source_digest``, the SHA-256 of a gym
domain's sensor spec file: resuming refuses a spec that has changed since.

Plans are plan-file text (``format_plan`` without a domain, so each rule keeps its own order
of conditions and actions); floats are written with ``repr`` and non-finite ones as the
strings "inf", "-inf", "nan": loading gives back the same state bit for bit.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import re
import tempfile
from collections.abc import Sequence
from os import PathLike
from pathlib import Path
from typing import Any

from samuel.domains.base import Domain
from samuel.errors import RuleSyntaxError, SamuelError
from samuel.lang.format import format_plan, format_plans
from samuel.lang.parse import PlanReader
from samuel.lang.rule import Plan
from samuel.learn.loop import Learner
from samuel.learn.settings import MAX_GENERATIONS, LearnSettings

FORMAT = "samuel-checkpoint"
VERSION = 1
FILENAME = "checkpoint.json"
_KEYS = ("domain", "options", "settings", "generation", "baseline", "next_id", "history",
         "best_test", "best_plan", "population")


class CheckpointError(SamuelError):
    """A checkpoint that is missing, damaged, or from another format version."""


def write_atomic(path: str | PathLike[str], text: str) -> None:
    """Replace ``path`` with ``text``: a temporary file in the same folder, fsync, rename.

    A reader (or a run killed at any moment) sees the old file or the new one, never a
    mixture. Failures raise ``SamuelError`` naming the path.
    """
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=folder)
    except OSError as e:
        raise SamuelError(f"cannot write {path}: {e.strerror or e}") from None
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="\n") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException as e:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        if isinstance(e, OSError):
            raise SamuelError(f"cannot write {path}: {e.strerror or e}") from None
        raise
    with contextlib.suppress(OSError):  # make the rename durable, where possible
        dir_fd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(dir_fd)
        finally:
            os.close(dir_fd)


_TEMPORARY = re.compile(r"\.(checkpoint\.json|log\.csv|config\.toml|best\.plan|result\.json"
                        r"|table[12]\.(?:json|md))\.[A-Za-z0-9_]{8}\.tmp")
"""The names of the temporary files ``write_atomic`` (and ``save_plan``) make for a run's
files and a reproduce's (``tempfile.mkstemp``: 8 characters)."""


def remove_temporaries(folder: str | PathLike[str]) -> list[Path]:
    """Delete the temporary files ``write_atomic`` left in ``folder`` when its process was
    killed while writing (SIGKILL runs no cleanup; one run piled up eight such copies of
    its checkpoint). Only for the holder of the folder's run lock
    (``samuel.run.lock.hold_run``): another writer's temporary file would go."""
    removed = []
    with contextlib.suppress(OSError):
        for p in Path(folder).iterdir():
            if _TEMPORARY.fullmatch(p.name) and p.is_file():
                with contextlib.suppress(OSError):
                    p.unlink()
                    removed.append(p)
    return removed


# -------------------------------------------------------------------------------- floats

def _out(x: Any) -> Any:
    """JSON-safe copy: non-finite floats become "inf", "-inf" or "nan"."""
    if isinstance(x, float) and not math.isfinite(x):
        return "nan" if math.isnan(x) else ("inf" if x > 0 else "-inf")
    if isinstance(x, dict):
        return {k: _out(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_out(v) for v in x]
    return x


def _num(x: Any, what: str) -> float:
    if isinstance(x, str) and x in ("inf", "-inf", "nan"):
        return float(x)
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        raise ValueError(f"{what} must be a number, got {x!r}")
    return float(x)


def _int(x: Any, what: str) -> int:
    if isinstance(x, bool) or not isinstance(x, int):
        raise ValueError(f"{what} must be a whole number, got {x!r}")
    return x


# ------------------------------------------------------------------------------ save/load

def learner_state(learner: Learner) -> dict[str, Any]:
    """The learner's whole state as a JSON-ready dict (see the module docstring)."""
    d = learner.domain
    return _out({
        "format": FORMAT,
        "version": VERSION,
        "domain": d.name,
        "options": dict(d.options),
        "settings": learner.settings.to_dict(),
        "generation": learner.generation,
        "baseline": float(learner.baseline),
        "next_id": learner.next_id,
        "history": [dict(r) for r in learner.history],
        "best_test": [float(v) for v in learner.best_test],
        "best_score": [float(v) for v in (learner.best_score or learner.best_test)],
        "best_plan": None if learner.best_plan is None else format_plan(learner.best_plan),
        "population": format_plans(learner.population),
        **({"source_digest": d.source_digest} if d.source_digest else {}),
    })


def save_checkpoint(learner: Learner, path: str | PathLike[str]) -> None:
    """Write the learner's state to ``path`` atomically."""
    write_atomic(path, json.dumps(learner_state(learner), allow_nan=False) + "\n")


def _plan(text: Any, read: PlanReader, what: str) -> Plan:
    if not isinstance(text, str):
        raise ValueError(f"{what} must be plan text, got {type(text).__name__}")
    try:
        return read(text, filename=what)
    except RuleSyntaxError as e:
        raise ValueError(f"{what}: line {e.line}: {e.reason}") from None


def _domain(state: dict[str, Any], where: str) -> Domain:
    """The run's domain, set up again; a file it was set up from that has changed since
    (``Domain.source_digest``: a gym domain's sensor spec) is refused by name, where the
    old plans would read as damaged or, worse, with other sensors' meanings."""
    from samuel import domains

    options = state["options"]
    spec = options.get("sensors") if isinstance(options.get("sensors"), str) else None
    try:
        domain = domains.make(state["domain"], **options)
    except SamuelError as e:
        if spec is None:  # the checkpoint is sound; the domain (not installed, or a
            raise CheckpointError(f"{where}: its domain {state['domain']} cannot be made "
                                  f"here: {e}") from None  # plugin that fails) is not
        raise CheckpointError(f"{where}: its domain does not set up from the sensor spec "
                              f"{spec} as that file is now: {e}") from None
    saved = state.get("source_digest")  # absent: written before digests, or no file
    if saved is not None and saved != domain.source_digest:
        raise CheckpointError(f"{where}: the sensor spec {spec} has changed since the run "
                              f"started; --resume needs it as it was (restore the file, or "
                              f"start a new run from it)")
    return domain


def learner_from_state(state: dict[str, Any], backend: Any = None,
                       observers: Sequence[Any] = (), where: str = "checkpoint") -> Learner:
    """Rebuild a ``Learner`` from ``learner_state`` output; raises ``CheckpointError``."""

    if not isinstance(state, dict) or state.get("format") != FORMAT:
        raise CheckpointError(f"{where} is not a samuel checkpoint")
    version = state.get("version")
    if version != VERSION:
        raise CheckpointError(f"{where} has format version {version!r}; this samuel reads "
                              f"version {VERSION} only")
    missing = [k for k in _KEYS if k not in state]
    if missing:
        raise CheckpointError(f"{where} is damaged: missing key {missing[0]!r}")
    try:
        if not isinstance(state["domain"], str) or not isinstance(state["options"], dict):
            raise ValueError("domain must be a name and options a table")
        domain = _domain(state, where)
        raw = dict(state["settings"])
        raw.setdefault("extract_screen", 0)  # written before the extraction was validated
        raw.setdefault("extract_pool", 0)  # written before extraction took rounds
        raw.setdefault("extract_rounds", 1)
        raw.setdefault("validate_episodes", 0)  # written before validation
        if "bid_bias" in raw:
            raw["bid_bias"] = _num(raw["bid_bias"], "settings.bid_bias")
        settings = LearnSettings.from_dict(raw)
        history = state["history"]
        if not isinstance(history, list) or not all(isinstance(r, dict) for r in history):
            raise ValueError("history must be a list of records")
        history = [{k: (_num(v, f"history.{k}") if isinstance(v, str) else v)
                    for k, v in r.items()} for r in history]
        for r in history:
            _int(r.get("generation"), "history.generation")
            for k, v in r.items():
                _num(v, f"history.{k}")
        best_test = state["best_test"]
        if not isinstance(best_test, list) or len(best_test) != 2:
            raise ValueError("best_test must be a pair of numbers")
        best_test = (_num(best_test[0], "best_test"), _num(best_test[1], "best_test"))
        best_score = state.get("best_score", list(best_test))
        if not isinstance(best_score, list) or len(best_score) != 2:
            raise ValueError("best_score must be a pair of numbers")
        best_score = (_num(best_score[0], "best_score"), _num(best_score[1], "best_score"))
        population = state["population"]
        if not isinstance(population, list) or not population:
            raise ValueError("population must be a non-empty list of plans")
        read = PlanReader(domain, stat_bounds=True)  # the plans share most rules: each
        # body parsed once; statistics learning could not update are damage
        plans = [_plan(t, read, f"population[{i}]") for i, t in enumerate(population)]
        if len(plans) != settings.population:
            raise ValueError(f"population holds {len(plans)} plans, settings.population "
                             f"is {settings.population}")
        best = state["best_plan"]
        best_plan = None if best is None else _plan(best, read, "best_plan")
        generation = _int(state["generation"], "generation")
        if not 0 <= generation <= MAX_GENERATIONS + 1:  # +1: saved after the last
            raise ValueError(f"generation {generation} is out of range (0 to "
                             f"{MAX_GENERATIONS + 1})")
        baseline = _num(state["baseline"], "baseline")
        if not math.isfinite(baseline):
            raise ValueError(f"baseline must be a finite number, got {baseline}")
        next_id = _int(state["next_id"], "next_id")
        for i, plan in enumerate(plans):
            ids = [r.id for r in plan.rules]
            if len(set(ids)) != len(ids):
                raise ValueError(f"population[{i}] holds two rules with one id")
        top = max((r.id for plan in plans for r in plan.rules), default=0)
        if next_id <= top:
            raise ValueError(f"next_id {next_id} is not above the largest rule id, {top}")
        return Learner(domain, settings, plans, backend=backend, observers=observers,
                       generation=generation, baseline=baseline, next_id=next_id,
                       history=history, best_plan=best_plan, best_test=best_test,
                       best_score=best_score)
    except CheckpointError:
        raise
    except (ValueError, TypeError, AttributeError, OverflowError, SamuelError) as e:
        msg = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise CheckpointError(f"{where} is damaged: {msg}") from None


def load_checkpoint(path: str | PathLike[str], backend: Any = None,
                    observers: Sequence[Any] = ()) -> Learner:
    """Read a checkpoint file (or ``DIR/checkpoint.json``) back into a ``Learner``."""
    path = Path(path)
    if path.is_dir():
        if path.name == FILENAME:
            raise CheckpointError(f"checkpoint {path} is a folder, not a file")
        path = path / FILENAME
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        config = path.parent / "config.toml"
        hint = ""
        if config.is_file() and (path.parent / "log.csv").is_file():  # train's files
            hint = (f": the run there stopped during generation 0, before its first "
                    f"checkpoint; samuel train --config {config} starts it again")
        elif config.is_file() and (path.parent / "best.plan").is_file():
            # a run folder of samuel reproduce keeps its plan and settings alone
            hint = (f": {path.parent} keeps only the plan and settings of its run (samuel "
                    f"reproduce keeps no checkpoints); samuel train --config {config} "
                    f"makes the same run again")
        elif not path.parent.is_dir():
            hint = f": there is no folder {path.parent}"
        elif not any(path.parent.iterdir()):
            hint = f": {path.parent} is an empty folder, not a run's"
        else:
            hint = (f": {path.parent} is not a run folder of samuel train (it has no "
                    f"{FILENAME}, config.toml or log.csv of a run)") \
                if not (path.parent / "config.toml").is_file() else hint
        raise CheckpointError(f"no checkpoint at {path}{hint}") from None
    except OSError as e:
        raise CheckpointError(f"cannot read checkpoint {path}: {e.strerror or e}") from None
    except UnicodeDecodeError:
        raise CheckpointError(f"checkpoint {path} is damaged: not UTF-8 text") from None
    try:
        state = json.loads(text)
    except json.JSONDecodeError as e:
        raise CheckpointError(f"checkpoint {path} is damaged: not valid JSON ({e.msg}; "
                              f"line {e.lineno}, column {e.colno})") from None
    except (RecursionError, ValueError) as e:  # nested too deep; a 4,300-digit number
        why = "nested too deeply" if isinstance(e, RecursionError) else str(e)
        raise CheckpointError(f"checkpoint {path} is damaged: not valid JSON "
                              f"({why})") from None
    return learner_from_state(state, backend, observers, where=f"checkpoint {path}")


class Checkpointer:
    """Observer: save the learner's state to ``path`` after every ``every``-th generation
    and after the last one."""

    read_only = True  # writes a file, changes nothing (``samuel.learn.loop.Observer``)

    def __init__(self, path: str | PathLike[str], every: int = 1) -> None:
        self.path = Path(path)
        self.every = max(int(every), 1)

    def on_generation(self, learner: Learner, record: dict[str, Any]) -> None:
        last = record["generation"] >= learner.settings.generations
        if last or (record["generation"] + 1) % self.every == 0:
            save_checkpoint(learner, self.path)
