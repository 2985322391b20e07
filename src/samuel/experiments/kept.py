"""A reproduce's runs kept as each one ends, so that a stopped reproduce loses no finished run.

Every run of a table depends only on the protocol and its own seed. When a run ends, its
folder ``OUT/runs/NAME`` gets its files (``best.plan``, ``config.toml``) and then, last,
``result.json``: everything the table needs from the run, with the table and protocol it
belongs to, written atomically. A run folder with a ``result.json`` is a finished run; one
without is not (a run stopped while writing its files leaves no ``result.json``).

A later reproduce of the same table and protocol (every field: runs, generations, seeds,
drift, ...) into the same folder takes the finished runs' results instead of running them
again, and its table is the one an uninterrupted reproduce makes (apart from the measured
times). A folder holding finished runs (or a table) of another table or protocol is refused
(``SamuelError``) rather than mixed with.

``result.json``::

    {"format": "samuel-reproduce-run", "version": 1, "table": "table1",
     "protocol": {"runs": 10, "generations": 100, ...},
     "result": {"run": 3, "seed": ..., "curve": [[0, 0.12], ...], "best_plan": "...", ...}}
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from dataclasses import asdict, fields
from pathlib import Path
from typing import Any

from samuel.errors import SamuelError
from samuel.run.checkpoint import remove_temporaries, write_atomic

RESULT = "result.json"
FORMAT = "samuel-reproduce-run"
VERSION = 1
TABLES = ("table1", "table2")


def record(protocol: Any) -> dict[str, Any]:
    """The protocol as ``result.json`` holds it (JSON's numbers: read back equal)."""
    return json.loads(json.dumps(asdict(protocol)))


def keep_run(run_dir: Path, table: str, protocol: Any, result: dict[str, Any],
             files: dict[str, str]) -> dict[str, Any]:
    """Write a finished run's ``files`` (name: text) into ``run_dir``, then its
    ``result.json``, each atomically; returns the result as read back from the JSON, so
    that a run made now and one kept from before are the same values."""
    run_dir.mkdir(parents=True, exist_ok=True)
    for name, text in files.items():
        write_atomic(run_dir / name, text)
    text = json.dumps({"format": FORMAT, "version": VERSION, "table": table,
                       "protocol": record(protocol), "result": result}, indent=1) + "\n"
    write_atomic(run_dir / RESULT, text)
    return json.loads(text)["result"]


def _read(path: Path) -> dict[str, Any] | None:
    """A ``result.json`` of this format, or None (missing, damaged: not a finished run)."""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError):
        return None
    if not isinstance(data, dict) or data.get("format") != FORMAT \
            or data.get("version") != VERSION or not isinstance(data.get("result"), dict):
        return None
    return data


def finished(out: Path, table: str, protocol: Any,
             names: Iterable[str]) -> dict[str, dict[str, Any]]:
    """The results kept in ``out/runs/NAME/result.json`` for the runs ``names`` of this
    table and protocol: {name: result}."""
    want = record(protocol)
    kept = {}
    for name in names:
        data = _read(out / "runs" / name / RESULT)
        if data is not None and data.get("table") == table and data.get("protocol") == want:
            kept[name] = data["result"]
    return kept


def differences(there: dict[str, Any], here: dict[str, Any], order: Iterable[str]) -> str:
    """How a stored protocol departs from this one: "runs 2 there, 10 here; ..."."""
    keys = [k for k in order if there.get(k, None) != here.get(k, None)]
    keys += sorted(k for k in set(there) - set(order) if k not in here)
    return "; ".join(f"{k} {there[k] if k in there else '(not given)'} there, "
                     f"{here[k] if k in here else '(not given)'} here" for k in keys)


def check_folder(out: Path, table: str, protocol: Any) -> None:
    """Refuse (``SamuelError``) an ``out`` that holds finished runs or a table of another
    table or protocol: a reproduce continues only its own."""
    want = record(protocol)
    order = [f.name for f in fields(protocol)]
    found: list[tuple[Path, str, Any]] = []  # (file, its table, its protocol)
    for name in TABLES:
        path = out / f"{name}.json"
        if path.is_file():
            try:
                data = json.loads(path.read_text(encoding="utf-8"))
            except (OSError, UnicodeDecodeError, ValueError):
                data = None
            found.append((path, name, data.get("protocol") if isinstance(data, dict)
                          else None))
    runs = out / "runs"
    if runs.is_dir():
        for path in sorted(runs.glob(f"*/{RESULT}")):
            data = _read(path)
            if data is not None:
                found.append((path, data.get("table"), data.get("protocol")))
    for path, name, stored in found:
        where = path.relative_to(out)
        if name != table:
            raise SamuelError(f"--out {out} holds {name}'s results ({where}), not "
                              f"{table}'s: give another --out")
        if stored != want:
            apart = (differences(stored, want, order) if isinstance(stored, dict)
                     else "its protocol unreadable")
            raise SamuelError(f"--out {out} holds results of {table} with another "
                              f"protocol ({where}: {apart}): give another --out (the "
                              f"command that made them continues them there)")


def clear_temporaries(out: Path, names: Iterable[str]) -> None:
    """Delete the temporary files a writer killed mid-write left in the run folders
    ``names`` (only for the holder of ``out``'s lock, ``samuel.run.lock.hold_run``)."""
    for name in names:
        if (out / "runs" / name).is_dir():
            remove_temporaries(out / "runs" / name)


def wall_line(summary: dict[str, Any]) -> str:
    """The table's wall time line: this invocation's, and how many runs it took as kept."""
    reused = summary.get("reused_runs", 0)
    told = (f" (this invocation's; {reused} of its runs were kept from an earlier one)"
            if reused else "")
    return f"Wall time: {summary['wall_seconds']:.0f} s{told}."
