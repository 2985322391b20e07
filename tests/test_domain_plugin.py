"""A domain of one's own (docs/domains.md): the page's module, installed as a package with
an entry point, is a domain of every command, on the pool of workers too, and learns."""

from __future__ import annotations

import csv
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "domains.md"


def _blocks(language: str) -> list[str]:
    """The page's code blocks in ``language``: Python, the module then its use."""
    return re.findall(rf"```{language}\n(.*?)```", PAGE.read_text(), re.S)


def _install(site: Path, entry: str = "docking = mydocking:DockingDomain") -> None:
    """The page's module as package ``mydocking``, with a dist-info that declares it."""
    (site / "mydocking").mkdir(parents=True)
    (site / "mydocking" / "__init__.py").write_text(_blocks("python")[0])
    info = site / "mydocking-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: mydocking\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(f"[samuel.domains]\n{entry}\n")


def _samuel(site: Path, cwd: Path, *argv: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(site)}
    return subprocess.run([sys.executable, "-c", "import sys; from samuel.cli import main; "
                           "sys.exit(main(sys.argv[1:]))", *argv], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=600)


def test_the_pages_domain_is_a_domain_of_every_command_and_learns(tmp_path):
    site = tmp_path / "site"
    _install(site)
    listed = _samuel(site, tmp_path, "domains")
    assert listed.returncode == 0, listed.stderr
    assert "docking: stop a boat at a dock" in listed.stdout
    assert re.search(r"control thrust\s+-2 -1 0 1 2", listed.stdout)
    (tmp_path / "general.plan").write_text("IF\nTHEN thrust is ANY\n")
    walk = _samuel(site, tmp_path, "eval", "docking", "general.plan", "--episodes", "500",
                   "--json")
    assert walk.returncode == 0, walk.stderr
    random_walk = json.loads(walk.stdout)["success_rate"]
    # learning on the pool of two workers, stopped after 10 generations and resumed
    out = tmp_path / "runs" / "d"
    flags = ["--seed", "1", "--workers", "2", "--quiet"]
    done = _samuel(site, tmp_path, "train", "docking", "--generations", "10", "--out",
                   str(out), *flags)
    assert done.returncode == 0, done.stderr
    done = _samuel(site, tmp_path, "train", "--resume", str(out), "--generations", "20",
                   "--quiet")
    assert done.returncode == 0, done.stderr
    with open(out / "log.csv", newline="") as f:
        assert [int(r["generation"]) for r in csv.DictReader(f)] == list(range(21))
    learned = _samuel(site, tmp_path, "eval", "docking", str(out / "best.plan"),
                      "--episodes", "500", "--json")
    assert learned.returncode == 0, learned.stderr
    rate = json.loads(learned.stdout)["success_rate"]
    assert random_walk < 0.15 and rate > random_walk + 0.5, (random_walk, rate)
    # the same run in one go, on this process alone: the same plan
    again = _samuel(site, tmp_path, "train", "docking", "--generations", "20", "--out",
                    str(tmp_path / "serial"), "--seed", "1", "--workers", "1", "--quiet")
    assert again.returncode == 0, again.stderr
    assert (tmp_path / "serial" / "best.plan").read_text() == (out / "best.plan").read_text()
    shown = _samuel(site, tmp_path, "show", str(out / "best.plan"), "--domain", "docking",
                    "--set", "noise=0")
    assert shown.returncode == 0 and "thrust is" in shown.stdout, shown.stderr
    for picture in ("ep.png", "ep.gif"):  # the readings and settings over the episode
        drawn = _samuel(site, tmp_path, "render", "docking", str(out / "best.plan"),
                        "--out", str(tmp_path / picture))
        assert drawn.returncode == 0, drawn.stderr
        assert (tmp_path / picture).stat().st_size > 1000


@pytest.mark.parametrize("entry, words", [
    ("dock = mydocking:DockingDomain", "its class is named 'docking'"),
    ("docking = mydocking:nothing", "cannot be loaded: AttributeError"),
    ("docking = mydocking:np", "is not a samuel.domains.Domain subclass"),
])
def test_a_broken_entry_point_is_one_line(tmp_path, entry, words):
    site = tmp_path / "site"
    _install(site, entry)
    name = entry.split(" = ")[0]
    done = _samuel(site, tmp_path, "eval", name, "x.plan")
    assert done.returncode == 2, done.stderr
    assert len(done.stderr.strip().splitlines()) == 1 and words in done.stderr, done.stderr
    listed = _samuel(site, tmp_path, "domains")  # the others still listed
    assert listed.returncode == 0 and "auv: " in listed.stdout and words in listed.stdout


def test_a_domain_that_fails_to_set_up_is_one_line(tmp_path):
    site = tmp_path / "site"
    _install(site, "broken = mydocking:Broken")
    with open(site / "mydocking" / "__init__.py", "a") as f:
        f.write("\n\nclass Broken(DockingDomain):\n    name = 'broken'\n\n"
                "    def setup(self):\n        raise ValueError('boom\\nsecond line')\n")
    done = _samuel(site, tmp_path, "eval", "broken", "x.plan")
    assert done.returncode == 2 and "Traceback" not in done.stderr, done.stderr
    assert len(done.stderr.strip().splitlines()) == 1
    assert "failed to set up: ValueError: boom" in done.stderr
    listed = _samuel(site, tmp_path, "domains")
    assert listed.returncode == 0 and "broken: does not load: " in listed.stdout


def test_entry_points_that_cannot_be_read_are_no_plugins(monkeypatch):
    """Another package's malformed metadata (importlib.metadata raises on it) is not
    samuel's failure. (numba, which scans entry points of its own, may still fail on it.)"""
    import importlib.metadata

    from samuel import domains

    def broken(**kw):
        raise TypeError("Pair.__new__() missing 1 required positional argument: 'value'")

    monkeypatch.setattr(importlib.metadata, "entry_points", broken)
    assert domains.plugins() == {}
    assert domains.names() == list(domains.REGISTRY)
    with pytest.raises(domains.DomainError, match="unknown domain 'nosuch'"):
        domains.make("nosuch")


def test_a_built_in_name_stays_built_in(tmp_path):
    site = tmp_path / "site"
    _install(site, "auv = mydocking:DockingDomain")
    listed = _samuel(site, tmp_path, "domains")
    assert listed.returncode == 0 and "docking" not in listed.stdout
    assert listed.stdout.count("\nauv: ") + listed.stdout.startswith("auv: ") == 1


def test_the_pages_python_use_and_package_work(tmp_path):
    """The page's Python snippet runs as written (and learns), and its pyproject.toml is a
    package setuptools builds with the module in it, runs/ folder or not."""
    site = tmp_path / "site"
    _install(site)
    module, use = _blocks("python")
    done = subprocess.run([sys.executable, "-c", use], cwd=tmp_path, capture_output=True,
                          text=True, timeout=600, env={**os.environ, "PYTHONPATH": str(site)})
    assert done.returncode == 0, done.stderr
    rate, thrust = done.stdout.split()
    assert float(rate) > 0.8 and int(thrust) in (-2, -1, 0, 1, 2)
    (toml,) = [b for b in _blocks("toml") if "[build-system]" in b]
    pkg = tmp_path / "pkg"
    (pkg / "runs" / "docking-s1").mkdir(parents=True)  # what samuel train leaves there
    (pkg / "pyproject.toml").write_text(toml)
    (pkg / "mydocking.py").write_text(module)
    import tomllib

    meta = tomllib.loads(toml)
    assert meta["project"]["entry-points"]["samuel.domains"] == \
        {"docking": "mydocking:DockingDomain"}
    pytest.importorskip("setuptools")
    built = subprocess.run([sys.executable, "-c", "from setuptools import setup; setup()",
                            "-q", "build", "--build-base", str(tmp_path / "build")], cwd=pkg,
                           capture_output=True, text=True, timeout=300)
    assert built.returncode == 0, built.stderr
    assert [p.name for p in (tmp_path / "build" / "lib").iterdir()] == ["mydocking.py"]
