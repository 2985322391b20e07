"""The ``samuel`` command line: list domains, train (from a config file, or resuming a
checkpoint), evaluate, explain decisions, show plans and draw pictures (learning curves,
episodes).

Bad input (an unknown domain or option, a malformed plan file, a value out of range) is
reported in one message naming what is wrong, with exit status 2 and no traceback.
"""

from __future__ import annotations

import argparse
import contextlib
import itertools
import json
import math
import os
import signal
import sys
import threading
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any, NoReturn

from samuel.errors import EvaluationError, SamuelError, SamuelWarning
from samuel.run.backends import BACKENDS, MAX_WORKERS, default_workers, one_blas_thread
from samuel.run.lock import hold_existing_run, hold_run

if TYPE_CHECKING:
    from samuel.domains.base import Domain

EXIT_USAGE = 2


class _Parser(argparse.ArgumentParser):
    """argparse that reports a usage error as one line, exit status 2."""

    def error(self, message: str, prog: str | None = None) -> NoReturn:
        self.exit(EXIT_USAGE, f"samuel: error: {message} (see '{prog or self.prog} --help')\n")


def _options(pairs: list[str]) -> dict[str, str]:
    out: dict[str, str] = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key.strip():
            raise SamuelError(f"--set expects KEY=VALUE, got {pair!r}")
        key, value = key.strip(), value.strip()
        if key in out and out[key] != value:  # which one was meant is not ours to guess
            told = "--set sensors and --sensors give two" if key == "sensors" else \
                f"--set {key} is given twice"  # main appends --sensors FILE last
            raise SamuelError(f"{told} ({key}={out[key]}, then {key}={value}): give each "
                              f"option once")
        out[key] = value
    return out


MAX_EPISODES = 10_000_000
"""Most episodes one ``eval`` takes, and the highest episode number ``explain`` and
``render`` reach: their seeds are made in one array."""
MAX_SEED = 2**63 - 1
MAX_RUNS = 10_000
"""Most runs one ``reproduce`` takes (the paper's tables have 10)."""


def _count(minimum: int, maximum: int | None = None):
    """An argparse type: a whole number in ``minimum`` .. ``maximum``."""
    def parse(text: str) -> int:
        try:
            if "_" in text:  # int() reads 1_0 as 10: a slip here, as in --set (Option)
                raise ValueError
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"expected a number >= {minimum}, got {value}")
        if maximum is not None and value > maximum:
            raise argparse.ArgumentTypeError(f"expected a number <= {maximum}, got {value}")
        return value
    return parse


_nonneg = _count(0)
_positive = _count(1)
_seed = _count(0, MAX_SEED)
_episodes = _count(1, MAX_EPISODES)
_episode = _count(0, MAX_EPISODES - 1)
_workers = _count(1, MAX_WORKERS)


def _real(minimum: float, maximum: float, *, above: bool = False):
    """An argparse type: a finite number in ``minimum`` .. ``maximum`` (``above``: more
    than ``minimum``)."""
    def parse(text: str) -> float:
        try:
            if "_" in text:
                raise ValueError
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
        if not (minimum < value if above else minimum <= value) or not value <= maximum:
            span = f"above {minimum:g}, up to {maximum:g}" if above else \
                f"in {minimum:g} .. {maximum:g}"  # NaN fails too
            raise argparse.ArgumentTypeError(f"expected a number {span}, got {text}")
        return value
    return parse


def _given(text: str) -> str:
    """An argparse type: a file, folder or address that is not the empty string."""
    if not text.strip():
        raise argparse.ArgumentTypeError("expected a name, got an empty string")
    return text


def _scheduler(text: str) -> str:
    """An argparse type: a Dask scheduler address the Dask backend takes (its form only:
    whether a scheduler answers there is known when the run starts)."""
    from samuel.run.backends import check_scheduler

    try:
        check_scheduler(_given(text))
    except SamuelError as e:
        raise argparse.ArgumentTypeError(str(e)) from None
    return text


_RUN_DIR_HELP = ("a domain name, or a run folder that 'samuel train' wrote (its domain and "
                 "options; --set overrides them)")


def _domain_and_plan(args: argparse.Namespace) -> tuple[Domain, str, dict[str, Any], Any]:
    """The domain and plan file of ``DOMAIN PLAN`` or ``RUN_DIR [PLAN]``, the options to
    name, and the CPS settings to decide with: a run folder gives the domain and options
    of its ``config.toml`` (``--set`` and ``--sensors`` override them), its ``best.plan``
    and the run's own selection (``bid_bias``), so a plan is tested in the world and the
    way it was learned in without repeating every option. A name that is both a domain
    and a run folder here is the domain when a plan is given (``./NAME`` is the folder)."""
    from samuel import domains
    from samuel.cps.evaluate import CPSSettings

    options = _options(args.options)
    target = Path(args.domain)
    known = args.domain in domains.names() or args.domain.startswith(domains.GYM_PREFIX)
    is_run = target.is_dir() and (target / "config.toml").is_file()
    if is_run and (args.plan is None or not known or os.sep in args.domain):
        if args.plan is None and not (target / "best.plan").is_file():
            go_on = f"samuel train --resume {target} continues it" \
                if (target / "checkpoint.json").is_file() else \
                f"it stopped in generation 0: samuel train --config " \
                f"{target / 'config.toml'} starts it again"
            raise SamuelError(f"the run in {target} has no best.plan yet ({go_on}); or "
                              f"give a plan: samuel {args.command} {target} PLAN")
        return _run_folder(target, args.plan, options)
    if target.is_dir() and not known:
        raise SamuelError(f"{target} is a folder without a config.toml: give DOMAIN PLAN, "
                          f"or a run folder that 'samuel train' wrote (or a run of "
                          f"'samuel reproduce table1': its runs/run-NN)")
    if not known and target.is_file():
        raise SamuelError(f"{target} is a file where the domain goes: give DOMAIN PLAN "
                          f"(samuel {args.command} DOMAIN {args.domain}), or a run folder")
    if not known and (os.sep in args.domain or args.domain.startswith(".")) \
            and not target.exists():
        raise SamuelError(f"no such run folder: {args.domain}")
    domain = domains.make(args.domain, **options)  # an unknown domain: said first
    if args.plan is None:
        raise SamuelError(f"give a plan file: samuel {args.command} {args.domain} PLAN "
                          f"(or a run folder in place of the domain)")
    if is_run:
        print(f"samuel: note: {args.domain} is also a run folder here; "
              f"{os.path.join('.', args.domain)} takes its domain and options",
              file=sys.stderr)
    return domain, args.plan, options, CPSSettings()


def _run_folder(folder: Path, plan: str | None,
                options: dict[str, Any]) -> tuple[Domain, str, dict[str, Any], Any]:
    """``_domain_and_plan`` for a run folder; a sensor spec changed since the run started
    (its checkpoint's digest) is refused, as ``--resume`` refuses it: the plan's sensors
    would read other things."""
    from samuel import domains
    from samuel.run.checkpoint import FILENAME
    from samuel.run.config import differences, differences_text, read_config

    saved = folder / "config.toml"
    try:
        state = json.loads((folder / FILENAME).read_text())
        state = state if isinstance(state, dict) else {}
    except (OSError, ValueError):
        state = {}  # no readable checkpoint: config.toml is all there is
    own = isinstance(state.get("domain"), str) and isinstance(state.get("options"), dict)
    cfg = None
    made: Domain | None = None
    try:
        cfg = read_config(saved)
        name = cfg.run.get("domain")
        if not name:
            raise SamuelError(f"{saved} names no domain")
        apart = differences(cfg, state["domain"], state["options"]) if own else {}
    except SamuelError as err:
        if not own:
            raise
        name, base = state["domain"], state["options"]
        made = domains.make(name, **{**base, **options})  # first: if the run's own domain
        # cannot be made either (a module or spec file gone), that is the one message
        print(f"samuel: note: {err}; using the run's own domain and options, from its "
              f"checkpoint", file=sys.stderr)
    else:
        base = cfg.options
        if apart:  # the run's own world, which --resume continues
            told = {k: v for k, v in apart.items() if k not in options}
            if told:
                print(f"samuel: note: {saved} was edited since the run "
                      f"({differences_text(told)}); using the run's own options, from its "
                      f"checkpoint (--set chooses others)", file=sys.stderr)
            name, base = state["domain"], state["options"]
    domain = made if made is not None else domains.make(name, **{**base, **options})
    if "sensors" not in options:
        digest = state.get("source_digest")
        if digest is not None and digest != domain.source_digest:
            raise SamuelError(f"the sensor spec {domain.options.get('sensors')} has changed "
                              f"since the run in {folder} started, so its plans would read "
                              f"other sensors: restore the file, or give --sensors FILE to "
                              f"test them with it anyway")
    defaults = type(domain).resolve({})  # name only what the run set, and --set
    shown = {k: v for k, v in base.items() if defaults.get(k) != v}
    return domain, plan or str(folder / "best.plan"), {**shown, **options}, \
        _run_selection(state, cfg, domain)


def _run_selection(state: dict[str, Any], cfg: Any, domain: Domain) -> Any:
    """The CPS settings a run decided with (its ``bid_bias``: greedy unless the run set
    another), from its checkpoint, else its config.toml; the defaults if neither says."""
    from samuel.cps.evaluate import CPSSettings
    from samuel.learn.settings import LearnSettings
    from samuel.learn.worker import cps_settings

    raw = state.get("settings") if isinstance(state.get("settings"), dict) else None
    try:
        if raw is not None and "bid_bias" in raw:
            own = float(raw["bid_bias"])  # "inf" reads as inf
            said = cfg.learn.get("bid_bias") if cfg is not None else None
            if said is not None and float(said) != own:
                print(f"samuel: note: config.toml says bid_bias {float(said):g}, the run "
                      f"selected with {own:g} (its checkpoint): deciding as the run did",
                      file=sys.stderr)
            return CPSSettings(bid_bias=own)
        if cfg is not None:
            return cps_settings(LearnSettings.for_domain(domain, **cfg.learn))
    except (TypeError, ValueError, SamuelError):
        pass  # an unreadable value: the run would not resume either; decide greedily
    return CPSSettings()


def _plan_target(sub: argparse.ArgumentParser) -> None:
    """``DOMAIN PLAN`` or ``RUN_DIR [PLAN]`` (``_domain_and_plan`` reads them)."""
    sub.add_argument("domain", metavar="DOMAIN|RUN_DIR", help=_RUN_DIR_HELP)
    sub.add_argument("plan", nargs="?", metavar="PLAN",
                     help="a plan file (default with RUN_DIR: RUN_DIR/best.plan)")


def _one_episode(sub: argparse.ArgumentParser) -> None:
    """``--seed S --episode E``: episode E of those ``samuel eval --seed S`` runs."""
    sub.add_argument("--seed", type=_seed, default=0,
                     help="episode seeds as in 'samuel eval --seed' (default 0)")
    sub.add_argument("--episode", type=_episode, default=0,
                     help="episode number (default 0)")


def _domain_options(sub: argparse.ArgumentParser,
                    sensors: str = "gym: domains: a sensor spec file") -> None:
    """``--set KEY=VALUE ...`` and ``--sensors FILE``, the domain's options."""
    sub.add_argument("--set", dest="options", action="append", default=[],
                     metavar="KEY=VALUE")
    sub.add_argument("--sensors", metavar="FILE", type=_given, help=sensors)


def build_parser() -> argparse.ArgumentParser:
    from samuel import __version__

    p = _Parser(prog="samuel", description="Learn reactive IF-THEN rules with SAMUEL.")
    p.add_argument("--version", action="version", version=f"samuel {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    dm = sub.add_parser("domains", help="list the domains with their sensors, controls and "
                                        "options")
    dm.add_argument("domain", nargs="?", metavar="DOMAIN",
                    help="only this domain, as its options set it up (gym:ENV_ID too)")
    dm.add_argument("--set", dest="options", action="append", default=[], metavar="KEY=VALUE")
    dm.add_argument("--sensors", metavar="FILE", type=_given,
                    help="gym: domains: a sensor spec file")

    t = sub.add_parser("train", help="learn a plan in a domain")
    t.add_argument("domain", nargs="?",
                   help="the domain (optional when the --config file names one)")
    t.add_argument("--config", metavar="FILE", type=_given,
                   help="a TOML file of settings (samuel.run.config); flags override it")
    t.add_argument("--resume", metavar="DIR", type=_given,
                   help="continue the run in DIR from its checkpoint (with --generations: "
                        "to that generation)")
    t.add_argument("--generations", type=_nonneg, help="generations to run (default 100)")
    t.add_argument("--population", type=_count(2), help="plans (default 100)")
    t.add_argument("--episodes", type=_positive,
                   help="episodes per evaluation of a plan (default 20)")
    t.add_argument("--seed", type=_seed, default=None, help="run seed (default 0)")
    t.add_argument("--init-rules", metavar="FILE", type=_given,
                   help="seed the population with this plan file (default: the domain's "
                        "shipped initial rules if it has any, else adaptive initialization)")
    t.add_argument("--adaptive", action="store_true",
                   help="start from the maximally general rule even if the domain ships rules")
    t.add_argument("--out", metavar="DIR", type=_given,
                   help="run folder (default runs/DOMAIN-sSEED)")
    t.add_argument("--replace", action="store_true",
                   help="start anew in a run folder that holds a run, discarding it "
                        "(without it, such a folder is refused: --resume DIR continues it)")
    t.add_argument("--workers", type=_workers, default=None,
                   help="evaluation processes (default: every core; 1 = serial)")
    t.add_argument("--scheduler", metavar="ADDRESS", type=_scheduler,
                   help="evaluate on Dask: tcp://HOST:PORT (or HOST:PORT, ws://HOST:PORT) "
                        "of a running scheduler, whose workers do the work, or 'local' "
                        "for a LocalCluster of --workers processes")
    t.add_argument("--backend", choices=BACKENDS, default=None,
                   help="with more than one worker: a 'pool' of processes (the default) or "
                        "'threads' of this process, faster for one run of a compiled "
                        "domain (README)")
    t.add_argument("--set", dest="options", action="append", default=[], metavar="KEY=VALUE",
                   help="a domain option, e.g. --set mines=50")
    t.add_argument("--sensors", metavar="FILE", type=_given,
                   help="gym:ENV_ID domains: a sensor spec file (TOML, see "
                        "samuel.domains.gym_domain); same as --set sensors=FILE")
    t.add_argument("--quiet", action="store_true",
                   help="nothing per generation (default: a progress bar on a terminal, "
                        "else one line per generation)")

    e = sub.add_parser("eval", help="test a plan with frozen strengths")
    _plan_target(e)
    e.add_argument("--episodes", type=_episodes, default=100, help="episodes (default 100)")
    e.add_argument("--seed", type=_seed, default=0, help="episode seeds (default 0)")
    _domain_options(e)
    e.add_argument("--json", action="store_true", help="print one JSON object")

    r = sub.add_parser("reproduce", help="reproduce one of the paper's result tables")
    r.add_argument("table", choices=["table1", "table2"])
    r.add_argument("--runs", type=_count(1, MAX_RUNS), help="runs (default 10)")
    r.add_argument("--generations", type=_nonneg,
                   help="generations per run (default: table1 100, table2 50)")
    r.add_argument("--population", type=_count(2), help="plans per generation (default 100)")
    r.add_argument("--episodes", type=_positive,
                   help="episodes per plan evaluation (default 20)")
    r.add_argument("--seed", type=_seed, default=0, help="the experiment's seed (default 0)")
    r.add_argument("--out", metavar="DIR", type=_given,
                   help="output folder (default runs/TABLE, with --quick runs/TABLE-quick)")
    r.add_argument("--quick", action="store_true",
                   help="a small budget, seconds rather than minutes: the files and their "
                        "shape, not the paper's figures")
    r.add_argument("--drift", type=_real(0.0, 50.0, above=True), default=None,
                   help="table1: the drifting mines' speed, the AUV's drift option, above "
                        "0 (default 7, the paper's)")
    r.add_argument("--workers", type=_workers, default=None,
                   help="runs in parallel (default: every core)")
    r.add_argument("--backend", choices=BACKENDS, default=None,
                   help="the runs side by side in a 'pool' of processes (the default, "
                        "faster here) or in 'threads' of this process")
    r.add_argument("--quiet", action="store_true", help="no line per tested generation")

    b = sub.add_parser("bench", help="measure the engine's speed and memory")
    b.add_argument("--domain", default="auv", help="domain to measure (default auv)")
    b.add_argument("--quick", action="store_true",
                   help="a check of the figures' shape (37 s for auv here), not figures to "
                        "quote: 3 repeats (not 5), 2 generations after a 3-generation "
                        "warm-up (not 4 after 20), 2 paired rounds (not 12), and for auv a "
                        "protocol of 2 runs of 2 generations of 20 plans x 5 episodes "
                        "(not 10 x 10 of 100 x 20)")
    b.add_argument("--json", action="store_true", help="print one JSON object")
    b.add_argument("--set", dest="options", action="append", default=[], metavar="KEY=VALUE",
                   help="a domain option, as for 'samuel train'")
    b.add_argument("--sensors", metavar="FILE", type=_given,
                   help="gym: domains: a sensor spec file")

    s = sub.add_parser("show", help="check a plan file and print it in canonical form")
    s.add_argument("plan")
    s.add_argument("--domain", help="check the plan against this domain")
    s.add_argument("--stats", action="store_true",
                   help="a table of the rules ranked by strength and use, not the plan")
    s.add_argument("--set", dest="options", action="append", default=[], metavar="KEY=VALUE",
                   help="a domain option (with --domain)")
    s.add_argument("--sensors", metavar="FILE", type=_given,
                   help="gym: domains: a sensor spec file (with --domain)")

    x = sub.add_parser("explain", help="take one decision of an episode apart")
    _plan_target(x)
    _one_episode(x)
    x.add_argument("--step", type=_nonneg, default=0, help="decision number (default 0)")
    _domain_options(x)
    x.add_argument("--json", action="store_true", help="print one JSON object")

    tr = sub.add_parser("trace", help="one episode decision by decision: readings, "
                                      "settings and the rules that acted")
    _plan_target(tr)
    _one_episode(tr)
    _domain_options(tr)
    tr.add_argument("--json", action="store_true", help="print one JSON object")

    pr = sub.add_parser("prune", help="keep only the rules that decide: drop every action "
                                      "that never won a decision")
    _plan_target(pr)
    pr.add_argument("--episodes", type=_episodes, default=1000,
                    help="episodes whose winners are kept (default 1000)")
    pr.add_argument("--seed", type=_seed, default=0,
                    help="their seeds, as in 'samuel eval --seed' (default 0); both plans "
                         "are also scored on the episodes of --seed S+1")
    _domain_options(pr)
    pr.add_argument("--out", metavar="FILE", type=_given,
                    help="the pruned plan (default: beside PLAN, PLANNAME_pruned.plan)")
    pr.add_argument("--json", action="store_true", help="print one JSON object")

    pl = sub.add_parser("plot", help="draw the learning curve of a run folder, or compare "
                                     "several")
    pl.add_argument("run_dir", metavar="RUN_DIR", nargs="+",
                    help="a folder written by 'samuel train'; several: their test curves "
                         "side by side")
    pl.add_argument("--out", metavar="FILE", type=_given,
                    help="PNG or SVG by the extension (default RUN_DIR/learning_curve.png; "
                         "several folders: comparison.png here)")

    rd = sub.add_parser("render", help="draw one episode of a plan (frozen strengths)")
    _plan_target(rd)
    _one_episode(rd)
    _domain_options(rd, "a sensor spec file, for a domain that reads one (gym: domains "
                        "have no renderer)")
    rd.add_argument("--out", metavar="FILE.gif|FILE.png", type=_given,
                    help="a still picture of the whole episode (.png) or an animation (.gif) "
                         "(default: PLAN's folder, PLANNAME_episodeE.png)")
    return p


def _values_text(sensor) -> str:
    """What a plan may write for ``sensor``: its range and step, its hierarchy's nodes
    (``parent > children``) or its pattern length."""
    if sensor.kind == "pattern":
        return f"strings of {sensor.length} of 0 1 # (# = either)"
    if sensor.kind == "structured":
        return "; ".join(f"{parent} > {' '.join(kids)}" for parent, kids in sensor.children)
    values = list(sensor.values)
    steps = {b - a for a, b in itertools.pairwise(values)}
    text = (f"{values[0]} .. {values[-1]} step {steps.pop()}" if len(steps) == 1
            else " ".join(str(v) for v in values))
    if getattr(sensor, "none_value", False):
        text += ", INF (nothing sensed)"
    return text + (" (wraps)" if sensor.kind == "cyclic" else "")


def _print_domain(d: Domain, detail: bool = False) -> None:
    """A domain's summary, sensors with their values, controls with their settings, and
    the options it was set up with (made without any: the defaults). ``detail`` (one
    domain asked for): under each sensor and control, what its values mean
    (``Domain.sensor_meanings``, ``control_meanings``); each option on a line with its
    bounds and meaning, and the
    learning settings the domain sets apart from LearnSettings' defaults."""
    print(f"{d.name}: {d.summary}")
    width = max([10] + [len(x.name) for x in (*d.sensors, *d.controls)])  # one column
    sensed = d.sensor_meanings() if detail else {}
    does = d.control_meanings() if detail else {}
    for sensor in d.sensors:
        print(f"  sensor  {sensor.name:<{width}} {sensor.kind:<10} {sensor.n_values} values: "
              f"{_values_text(sensor)}")
        if sensed.get(sensor.name):  # one domain asked for: what the readings mean
            print(f"{'':10}{sensed[sensor.name]}")
    for control in d.controls:
        settings = " ".join(str(v) for v in control.settings)
        print(f"  control {control.name:<{width}} {settings}")
        if does.get(control.name):
            print(f"{'':10}{does[control.name]}")
    if not detail:
        opts = ", ".join(f"{k}={v}" for k, v in d.options.items())
        if opts:
            print(f"  options {opts}")
        return
    declared = type(d).OPTIONS
    for key, value in d.options.items():
        o = declared.get(key)
        bounds = f"({o.bounds_text()}) " if o is not None and o.bounds_text() else ""
        about = o.help if o is not None else ""
        print(f"  option  {f'{key}={value}':<18} {bounds}{about}".rstrip())
    learn = getattr(d, "learn_defaults", {})
    if learn:
        print("  learning (apart from the defaults): "
              + ", ".join(f"{k}={v}" for k, v in learn.items()))
    shipped = d.initial_plan_path()
    if shipped is not None:  # what train seeds with; samuel show PATH prints it
        print(f"  initial rules: {shipped}")
    if d.name == "dogfight":
        from samuel.domains.dogfight import adversary_plan_path

        print(f"  adversary's rules: {adversary_plan_path()}")


def cmd_domains(args: argparse.Namespace) -> int:
    from samuel import domains

    if args.domain:
        _print_domain(domains.make(args.domain, **_options(args.options)), detail=True)
        return 0
    if args.options:
        raise SamuelError("--set and --sensors set up one domain: name it (samuel domains "
                          "DOMAIN --set KEY=VALUE)")
    for name in domains.names():
        try:
            d = domains.make(name)
        except SamuelError as e:  # an installed package's domain that does not load
            print(f"{name}: does not load: {e}")
            continue
        _print_domain(d)
    print("gym:ENV_ID: any Gymnasium environment with Box, Discrete, MultiDiscrete or "
          "MultiBinary observations and Box, Discrete or MultiDiscrete actions (e.g. "
          "gym:CartPole-v1, or gym:MODULE:ENV_ID for one that importing MODULE registers; "
          "--sensors FILE names and bins its sensors; README, 'Gymnasium')")
    return 0


def _train_config(args: argparse.Namespace):
    """The run's configuration: the --config file (if any) overridden by the flags."""
    from samuel.run.config import read_config, resolve

    learn = {k: getattr(args, k) for k in ("seed", "generations", "population", "episodes")
             if getattr(args, k) is not None}
    return resolve(read_config(args.config) if args.config else None, domain=args.domain,
                   options=_options(args.options), learn=learn, workers=args.workers,
                   scheduler=args.scheduler, backend=args.backend, init_rules=args.init_rules,
                   adaptive=True if args.adaptive else None, out=args.out,
                   quiet=True if args.quiet else None)


def _summary(out: Path, learner, seeded: bool) -> None:
    """The closing lines of a run (``seeded``: its population began from --init-rules)."""
    history = learner.history
    if history and not any(r.get("success_rate", 0) > 0 for r in history):
        seed = "rules that succeed more often" if seeded else \
            "rules that succeed now and then (--init-rules FILE)"
        print(f"samuel: note: no training episode of generations 0 to "
              f"{history[-1]['generation']} was a success, so SPECIALIZE and GENERALIZE "
              f"never acted and crossover never "
              f"clustered (paper 2.3.2.1: adaptive initialization needs some successes); "
              f"seed the population with {seed}, train longer, or lower the success level "
              f"(gym: --set train_success=R)", file=sys.stderr)
    from samuel.run.progress import summary

    print(summary(out / "best.plan", learner))


def _run_extent(out: Path) -> str:
    """How far the run in ``out`` got, from its log and settings: "generations 0 .. 19
    done, of 0 .. 40", "finished: generations 0 .. 40" (cheap: the checkpoint may be
    megabytes; the log is never a row ahead of it)."""
    try:
        with open(out / "log.csv", encoding="utf-8") as f:
            done = max(sum(1 for line in f if line.strip()) - 1, 0)
        total = json.loads((out / "settings.json").read_text())["learn"]["generations"]
    except (OSError, ValueError, KeyError, TypeError):
        return "its checkpoint.json"
    last = "generation 0" if done == 1 else f"generations 0 .. {done - 1}"
    if done == 0:
        return "no generation done yet"
    return f"{last} done, of 0 .. {total}" if done <= total else f"finished: {last}"


def _refuse_reproduce_folder(out: Path) -> None:
    """A reproduce's table folder or one of its run folders is not a place to train: its
    ``best.plan`` and ``config.toml`` would be written over (``reproduce`` refuses a train
    run's folder the same way)."""
    held = [name for name in ("table1.json", "table2.json", "result.json")
            if (out / name).is_file()]
    if not held and (out / "runs").is_dir() and any((out / "runs").glob("*/result.json")):
        held = ["runs/*/result.json"]
    if held:
        raise SamuelError(f"--out {out} holds a samuel reproduce's results (it has "
                          f"{held[0]}): its best.plan would be written over; give another "
                          f"--out")


def _holds_run(out: Path, replace: bool) -> bool:
    """Whether ``out`` holds a run; refused (a SamuelError saying how to go on) unless
    ``replace``: a run's finished generations are not discarded unasked."""
    if not (out / "checkpoint.json").exists():
        return False
    try:
        with open(out / "checkpoint.json", "rb") as f:
            head = f.read(200)
    except OSError:
        head = b""
    if b'"samuel-checkpoint"' not in head and not (out / "settings.json").is_file():
        # another program's (a damaged one of samuel's has the run's settings.json beside
        # it): nothing of it is removed
        raise SamuelError(f"{out} has a checkpoint.json that is not a samuel run's: give "
                          f"another --out")
    if not replace:
        extent = _run_extent(out)
        go_on = "--generations N extends it" if extent.startswith("finished") else \
            "continues it"
        raise SamuelError(f"{out} holds a run ({extent}): samuel train --resume {out} "
                          f"{go_on}; --replace starts a new run there, discarding it; or "
                          f"give another --out")
    return True


def _discard_run(out: Path) -> list[str]:
    """Remove the old run's own files from ``out`` before a new run writes there (a new
    run stopped in its generation 0 leaves no mix of two runs); the other files left
    there (a plot, a pruned plan), by name."""
    from samuel.run.lock import LOCK_NAME
    from samuel.run.train import RUN_FILES

    for name in RUN_FILES:
        (out / name).unlink(missing_ok=True)
    return sorted(p.name for p in out.iterdir() if p.is_file()
                  and p.name != LOCK_NAME and not p.name.startswith("."))


def cmd_train(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from samuel import domains
    from samuel.lang.parse import load_plan
    from samuel.run.backends import make_backend
    from samuel.run.progress import make_progress
    from samuel.run.train import RUN_FILES, train

    if args.resume:
        return _resume(args)
    cfg = _train_config(args)
    if cfg.init_rules:  # absolute in the run's config.toml, so it reads from any folder
        cfg = replace(cfg, init_rules=os.path.abspath(cfg.init_rules))
    domain = domains.make(cfg.domain, **cfg.options)
    folder = domain.name.replace(":", "-").replace("/", "-")
    out = Path(cfg.out) if cfg.out else Path("runs") / f"{folder}-s{cfg.learn.seed}"
    seed_plan = None  # read before the run folder is made: a bad file leaves none
    if cfg.init_rules:
        seed_plan = load_plan(cfg.init_rules, domain, initial_mean=domain.initial_mean())
    elif not cfg.adaptive and domain.initial_plan_path() is not None:
        seed_plan = load_plan(domain.initial_plan_path(), domain,
                              initial_mean=domain.initial_mean())
    _refuse_reproduce_folder(out)
    if args.replace and cfg.init_rules and \
            Path(cfg.init_rules).resolve().parent == out.resolve() and \
            Path(cfg.init_rules).name in RUN_FILES:
        raise SamuelError(f"--init-rules {cfg.init_rules} is one of the files --replace "
                          f"removes from {out}: copy it elsewhere and give that")
    with hold_run(out):  # before any file is written: one run per folder
        held = _holds_run(out, args.replace)  # first: the one message
        _RUNNING[:] = [out]  # what a stop says is kept
        if cfg.init_rules and not seed_plan.rules:
            print(f"samuel: note: {cfg.init_rules} has no rules: the population starts "
                  f"from the maximally general rule alone", file=sys.stderr)
        backend = make_backend(cfg.workers, cfg.scheduler, cfg.backend)  # a bad one
        _note_idle(backend)
        _note_workers(backend, cfg.workers, None if args.workers is not None else
                      f"workers = {cfg.workers} in {args.config}")
        # (an unreachable scheduler, --backend threads with one) leaves a finished run's
        # files as they were, and is the only message
        if held:  # said even with --quiet: work is discarded
            left = _discard_run(out)
            stale = f"; {', '.join(left)} stay, of the old run" if left else ""
            print(f"samuel: note: replacing the run in {out} (--replace){stale}",
                  file=sys.stderr)
        try:
            with make_progress(cfg.quiet) as progress:
                learner = train(domain, cfg.learn, seed_plan, out, backend, (progress,),
                                config=replace(cfg, out=os.path.abspath(out)))
        except BaseException:
            _close(backend, stopping=True)
            raise
        _close(backend)
    _summary(out, learner, bool(cfg.init_rules))
    return 0


def _resume(args: argparse.Namespace) -> int:

    given = [flag for flag, value in (
        ("DOMAIN", args.domain), ("--config", args.config), ("--seed", args.seed),
        ("--population", args.population), ("--episodes", args.episodes),
        ("--init-rules", args.init_rules), ("--adaptive", args.adaptive),
        ("--out", args.out), ("--replace", args.replace), ("--sensors", args.sensors),
        ("--set", [o for o in args.options if not args.sensors  # main adds sensors=FILE
                   or o != f"sensors={args.sensors}"])) if value]
    if given:
        raise SamuelError(f"--resume continues a run as it was set up, so it takes only "
                          f"--generations, --workers, --scheduler, --backend and --quiet, "
                          f"not {', '.join(given)}")
    out = Path(args.resume)
    with hold_existing_run(out):  # one run per folder
        return _resume_in(out, args)


def _note_idle(backend: Any) -> None:
    """Say so when a Dask scheduler has no workers: the run waits for them, silently."""
    if getattr(backend, "name", "") == "dask" and not backend.workers_now():
        print(f"samuel: note: the Dask scheduler at {backend.scheduler} has no workers yet: "
              f"the run waits until one joins", file=sys.stderr)


def _note_workers(backend: Any, workers: int | None, given: str | None = None) -> None:
    """Say so when ``workers`` (``given``: where it was said; --workers N) goes unused: a
    running Dask scheduler's own workers do the evaluations. A note, not a refusal:
    scripts pass --workers whatever the backend."""
    if workers is not None and getattr(backend, "name", "") == "dask" and \
            backend.scheduler != "local":
        print(f"samuel: note: {given or f'--workers {workers}'} is ignored: the workers "
              f"of the Dask scheduler at {backend.scheduler} do the evaluations",
              file=sys.stderr)


def _resume_in(out: Path, args: argparse.Namespace) -> int:
    from samuel.run.backends import make_backend
    from samuel.run.config import read_config
    from samuel.run.progress import make_progress
    from samuel.run.train import resume

    saved = out / "config.toml"
    workers, kind, scheduler = args.workers, args.backend, args.scheduler
    run: dict = {}
    if saved.exists():  # as the run was started, unless said otherwise
        try:
            run = read_config(saved).run
        except SamuelError:
            pass  # resume says so, and writes it again from the checkpoint
        if workers is None and kind is None and scheduler is None:
            scheduler = run.get("scheduler")  # Dask again only if nothing else is asked
        workers = run.get("workers") if workers is None else workers
        if kind is None and not (args.scheduler and run.get("backend") == "threads"):
            kind = run.get("backend")  # a --scheduler given moves a threads run to Dask
    backend = make_backend(workers, scheduler, kind)
    _note_idle(backend)
    _note_workers(backend, args.workers)  # not the run's own: said when it began
    ran = _Generations()
    _RUNNING[:] = [out]  # what a stop says is kept
    try:
        with make_progress(args.quiet, resuming=str(out)) as progress:
            learner = resume(out, args.generations, backend, (progress, ran),
                             note=lambda text: print(f"samuel: note: {text}",
                                                     file=sys.stderr))
    except BaseException:
        _close(backend, stopping=True)
        raise
    _close(backend)
    if not ran.count and not args.quiet:
        print(f"samuel: note: the run in {out} had finished its "
              f"{learner.settings.generations} generations; --generations N, a new total "
              f"above {learner.settings.generations}, continues it (its last generation "
              f"keeps its test)", file=sys.stderr)
    _summary(out, learner, bool(run.get("init_rules")))
    return 0


class _Generations:
    """An observer that counts the generations a run makes (``--resume`` of a finished
    run makes none)."""

    read_only = True

    def __init__(self) -> None:
        self.count = 0

    def on_generation(self, learner, record) -> None:
        self.count += 1


def cmd_eval(args: argparse.Namespace) -> int:
    from samuel.cps.evaluate import evaluate
    from samuel.cps.rng import episode_seeds
    from samuel.lang.parse import load_plan

    domain, plan_file, given, cps = _domain_and_plan(args)
    plan = load_plan(plan_file, domain, initial_mean=domain.initial_mean())
    if not plan.rules:
        print(f"samuel: note: {plan_file} has no rules: every setting is drawn at random",
              file=sys.stderr)
    seeds = episode_seeds(args.seed, 0, 0, args.episodes, stream=9)[None]
    trace = evaluate(domain, [plan], seeds, settings=cps, learn=False, record=False)[0]
    result = {
        "domain": domain.name,
        "options": domain.options,
        "plan": str(plan_file),
        "episodes": args.episodes,
        "success_rate": trace.success_rate(),
        "mean_payoff": trace.fitness(),
        "mean_steps": float(trace.steps.mean()),
    }
    if trace.mean_return() is not None:  # a Gymnasium environment's own return, unclipped
        result["mean_return"] = trace.mean_return()
    if args.json:
        print(json.dumps(result))
    else:
        asked = [k for k in given if k in domain.options]
        shown = " (" + ", ".join(f"{k}={domain.options[k]}" for k in asked) + ")" \
            if asked else ""  # the options asked for, as the domain took them
        ret = f"  mean return {result['mean_return']:.6g}" if "mean_return" in result else ""
        print(f"{domain.name}{shown}: success {result['success_rate']:.1%}  mean payoff "
              f"{result['mean_payoff']:.4f}{ret}  over {args.episodes} episodes")
    return 0


def cmd_show(args: argparse.Namespace) -> int:
    from samuel.lang.format import format_plan
    from samuel.lang.parse import load_plan

    if args.options and not args.domain:
        raise SamuelError("--set and --sensors are domain options: give --domain D too")
    domain = _domain_to_read(args.domain, _options(args.options)) if args.domain else None
    # rules without STATS: with a domain, its starting strength, as train reads them;
    # without one, the starting strength is unknown, so they are printed without STATS
    unstated: set[tuple[int, str]] = set()
    start = {"initial_mean": domain.initial_mean()} if domain is not None else \
        {"unstated": unstated}
    plan = load_plan(args.plan, domain, **start)
    if not plan.rules:  # an empty or comment-only file: no output would say nothing
        print(f"samuel: note: {args.plan} has no rules", file=sys.stderr)
    elif domain is None:  # after the check, so that an error stays the only message
        print("samuel: note: checked the syntax only; --domain D also checks the sensors, "
              "values and starting strengths", file=sys.stderr)
    if args.stats:
        from samuel.cps.explain import format_rule_stats, rule_stats

        sys.stdout.write(format_rule_stats(rule_stats(plan, domain, width=None),
                                           max((len(r.actions) for r in plan.rules),
                                               default=1)))
        return 0
    sys.stdout.write(format_plan(plan, domain, unstated=unstated))
    return 0


def _domain_to_read(name: str, options: dict[str, Any]) -> Domain:
    """A domain to check plans against (``domains.make_to_read``)."""
    from samuel import domains

    return domains.make_to_read(name, **options)


def cmd_explain(args: argparse.Namespace) -> int:
    from samuel.cps.explain import explain, explain_json, format_explanation
    from samuel.lang.parse import load_plan

    domain, plan_file, _, cps = _domain_and_plan(args)
    plan = load_plan(plan_file, domain, initial_mean=domain.initial_mean())
    ex = explain(domain, plan, seed=args.seed, episode=args.episode, step=args.step,
                 settings=cps)
    sys.stdout.write(json.dumps(explain_json(ex)) + "\n" if args.json
                     else format_explanation(ex))
    return 0


@contextlib.contextmanager
def _no_second_interrupt(on: bool) -> Iterator[None]:
    """SIGINT ignored in the block (if ``on``, in the main thread): a stop that takes a
    moment says what it kept though a second SIGINT follows the first (``timeout -s INT``
    sends one to the command and one to its process group)."""
    if not on or threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


RUN_FOLDER_FILES = {"checkpoint.json": "a samuel train run's folder",
                    "log.csv": "a samuel train run's folder",
                    "config.toml": "a run's folder",
                    "result.json": "the folder of one run of a reproduce"}
"""Files that make a folder one run's, not a table's."""


def cmd_reproduce(args: argparse.Namespace) -> int:
    from dataclasses import replace
    from importlib import import_module

    from samuel.experiments.kept import finished
    from samuel.run.backends import make_backend

    experiment = import_module(f"samuel.experiments.{args.table}")
    protocol = experiment.QUICK if args.quick else experiment.Protocol()
    changes = {k: getattr(args, k) for k in ("runs", "generations", "population", "episodes")
               if getattr(args, k) is not None}
    if args.drift is not None:
        if args.table != "table1":
            raise SamuelError("--drift is an option of table1 only")
        changes["drift"] = args.drift
    protocol = replace(protocol, seed=args.seed, **changes)
    default = f"{args.table}-quick" if args.quick else args.table  # apart: a full table
    out = Path(args.out) if args.out else Path("runs") / default  # after it is no mix
    for name, what in RUN_FOLDER_FILES.items():  # its best.plan would be overwritten
        if (out / name).is_file():
            raise SamuelError(f"--out {out} is {what} (it has {name}): a reproduce writes "
                              f"a table's folder, with a best.plan of its own; give another "
                              f"--out")
    names = experiment.run_names(protocol)

    def said(note: str) -> None:  # even with --quiet: the runs are not made again
        print(f"samuel: note: {note}", file=sys.stderr)

    def stopped(how: str) -> str:
        kept = len(finished(out, args.table, protocol, names))
        if kept == 0:
            return f"samuel: {how} before any of the {len(names)} runs had ended"
        if kept == len(names):
            return (f"samuel: {how}: all {kept} runs are kept in {out}; the same command "
                    f"makes the table from them")
        return (f"samuel: {how}: {kept} of {len(names)} runs are kept in {out}; the same "
                f"command runs the rest")

    if out.is_dir() and not os.access(out, os.W_OK | os.X_OK):  # said now, not after
        raise SamuelError(f"--out {out}: this folder is not writable")  # the experiment
    with hold_run(out):  # one writer per folder (a file there: said now too)
        left = len(names) - len(finished(out, args.table, protocol, names))
        workers = min(args.workers or default_workers(), max(left, 1))
        backend = make_backend(workers, backend=args.backend)
        try:
            summary = experiment.reproduce(protocol, out, backend, verbose=not args.quiet,
                                           note=said)
        except (KeyboardInterrupt, _Terminated) as stop:
            _ending()
            _close(backend, stopping=True)  # the running runs lost, the rest kept
            with _no_second_interrupt(backend.name in ("pool", "serial")):
                if isinstance(stop, KeyboardInterrupt):
                    print(stopped("interrupted"), file=sys.stderr)
                    return 130
                print(stopped("terminated"), file=sys.stderr)
                return 128 + signal.SIGTERM
        finally:
            backend.close()
    print(experiment.markdown(summary))
    made = len(names) - summary["reused_runs"]
    files = "(best.plan, config.toml, result.json)"
    runs = (f" (every run's folder in {out / 'runs'} was there, kept)" if made == 0 else
            f" and each run's folder in {out / 'runs'} {files}" if made == len(names) else
            f" and the folders of the {made} runs made now in {out / 'runs'} {files}")
    print("wrote " + ", ".join(str(out / name) for name in sorted(experiment.OUTPUTS)) + runs)
    return 0


def cmd_bench(args: argparse.Namespace) -> int:
    from samuel import domains
    from samuel.run.bench import format_bench, run_bench

    options = _options(args.options)
    domains.make(args.domain, **options)  # an unknown domain or option: one clear error
    result = run_bench(args.domain, quick=args.quick, options=options)
    print(json.dumps(result) if args.json else format_bench(result))
    return 0


def cmd_trace(args: argparse.Namespace) -> int:
    from samuel.cps.replay import format_replay, replay, replay_json
    from samuel.lang.parse import load_plan

    domain, plan_file, _, cps = _domain_and_plan(args)
    plan = load_plan(plan_file, domain, initial_mean=domain.initial_mean())
    r = replay(domain, plan, seed=args.seed, episode=args.episode, settings=cps)
    sys.stdout.write(json.dumps(replay_json(r)) + "\n" if args.json else format_replay(r))
    return 0


def _score_json(score) -> dict[str, float]:
    """A ``samuel.cps.prune.Score`` as JSON: ``mean_return`` only where there is one."""
    return {k: v for k, v in vars(score).items() if v is not None}


def cmd_prune(args: argparse.Namespace) -> int:
    from samuel.cps.explain import EVAL_STREAM
    from samuel.cps.prune import MAX_ROUNDS, prune
    from samuel.cps.rng import episode_seeds
    from samuel.lang.format import save_plan
    from samuel.lang.parse import load_plan

    domain, plan_file, _, cps = _domain_and_plan(args)
    if not math.isinf(cps.bid_bias):
        raise SamuelError(f"the run chose settings with bid_bias {cps.bid_bias:g}, at random "
                          f"in proportion to the bids: prune keeps the winners of greedy "
                          f"selection (bid_bias inf), which that run did not use")
    plan_path = Path(plan_file)
    out = Path(args.out) if args.out else plan_path.with_name(f"{plan_path.stem}_pruned.plan")
    if out.resolve() == plan_path.resolve():
        raise SamuelError(f"--out {out} is the plan being pruned: give another file")
    if out.is_dir() or not out.parent.is_dir():  # said before the episodes run
        why = "is a folder" if out.is_dir() else \
            f"is in a folder that does not exist ({out.parent})"
        raise SamuelError(f"--out {out} {why}: give a plan file's name")
    plan = load_plan(plan_path, domain, initial_mean=domain.initial_mean())
    fresh_seed = args.seed + 1 if args.seed < MAX_SEED else 0
    seeds = episode_seeds(args.seed, 0, 0, args.episodes, stream=EVAL_STREAM)[None]
    fresh = episode_seeds(fresh_seed, 0, 0, args.episodes, stream=EVAL_STREAM)[None]
    result = prune(domain, plan, seeds, fresh)
    save_plan(result.plan, out, domain)
    if args.json:
        print(json.dumps({
            "domain": domain.name, "plan": str(plan_path), "out": str(out),
            "episodes": args.episodes, "seed": args.seed, "fresh_seed": fresh_seed,
            "rules": list(result.rules), "actions": list(result.actions),
            "exact": result.exact, "restored": result.restored,
            **{k: _score_json(getattr(result, k))
               for k in ("before", "after", "fresh_before", "fresh_after")}}))
        return 0
    (kr, tr), (ka, ta) = result.rules, result.actions
    ties = f", {result.restored} more to keep ties as they were" if result.restored else ""
    print(f"{domain.name}: kept {kr} of {tr} rules ({ka} of {ta} actions): those that won "
          f"a decision in {args.episodes} episodes of --seed {args.seed}{ties}")
    if not result.exact:
        print(f"samuel: note: after {MAX_ROUNDS} rounds some of those episodes still go "
              f"otherwise with the pruned plan", file=sys.stderr)
    for label, seed, a, b in (("those episodes", args.seed, result.before, result.after),
                              ("fresh episodes", fresh_seed, result.fresh_before,
                               result.fresh_after)):
        ret = "" if a.mean_return is None else \
            f", mean return {a.mean_return:.6g} -> {b.mean_return:.6g}"
        print(f"  {label} (--seed {seed}): success {a.success_rate:.1%} -> "
              f"{b.success_rate:.1%}, mean payoff {a.mean_payoff:.4f} -> "
              f"{b.mean_payoff:.4f}{ret}")
    print(f"wrote {out}")
    return 0


def cmd_plot(args: argparse.Namespace) -> int:
    from samuel.viz.plot import compare_runs, plot_run

    if len(args.run_dir) == 1:
        print(f"wrote {plot_run(args.run_dir[0], args.out)}")
    else:
        path = compare_runs(args.run_dir, args.out,
                            note=lambda text: print(f"samuel: note: {text}", file=sys.stderr))
        print(f"wrote {path}")
    return 0


def cmd_render(args: argparse.Namespace) -> int:
    from samuel.lang.parse import load_plan
    from samuel.viz.render import check_output, render, scene_for

    domain, plan_file, _, cps = _domain_and_plan(args)
    scene_for(domain)  # no renderer: say so before reading the plan
    plan_path = Path(plan_file)
    out = Path(args.out) if args.out else \
        plan_path.with_name(f"{plan_path.stem}_episode{args.episode}.png")
    check_output(out)
    plan = load_plan(plan_path, domain, initial_mean=domain.initial_mean())
    path, ep = render(domain, plan, out, seed=args.seed, episode=args.episode, settings=cps)
    print(f"wrote {path} ({domain.name}{domain.options_text()}, episode {args.episode} of "
          f"--seed {args.seed}: "
          f"{ep.outcome()} after {ep.steps} decisions, payoff {ep.payoff:.4f})")
    return 0


_RUNNING: list[Path] = []
"""The run folder the command trains in, if any: a stop says what it keeps."""


def _stopped(how: str) -> str:
    """``samuel: interrupted`` (or terminated), and for a run what its folder keeps and
    how to go on: its finished generations are in its checkpoint."""
    if not _RUNNING:
        return f"samuel: {how}"
    out = _RUNNING[0]
    if not (out / "checkpoint.json").exists():
        return f"samuel: {how} in generation 0 of the run in {out}: nothing to keep yet"
    return (f"samuel: {how}: the run in {out} keeps its checkpoint "
            f"({_run_extent(out)}); samuel train --resume {out} continues it")


def _close(backend: Any, stopping: bool = False) -> None:
    """Shut the backend's workers down; ``stopping`` (Ctrl-C, SIGTERM, an error), a
    pool's at once (``terminate``: the running tasks are lost, which the checkpoint or
    the kept runs do not need; ``close`` waits for every queued task). A pool's with
    Ctrl-C held off: a second Ctrl-C during its shutdown left it half closed, and its
    exit handler then printed a traceback. (A Dask cluster's shutdown keeps Ctrl-C.)"""
    with _no_second_interrupt(getattr(backend, "name", "") in ("pool", "serial")):
        if stopping and hasattr(backend, "terminate"):
            backend.terminate()
        backend.close()


class _Terminated(BaseException):
    """SIGTERM, raised where this process is, so that ``finally`` blocks shut the workers
    down (killed without it, a run left its pool's workers running, orphaned)."""


def _on_sigterm(signum: int, frame: object) -> None:
    raise _Terminated


COMMANDS = {"domains": cmd_domains, "train": cmd_train, "eval": cmd_eval, "show": cmd_show,
            "reproduce": cmd_reproduce, "explain": cmd_explain, "bench": cmd_bench,
            "plot": cmd_plot, "render": cmd_render, "prune": cmd_prune,
            "trace": cmd_trace}


def _warning_printer(shown: Any) -> Any:
    """A ``warnings.showwarning`` that prints samuel's own warnings as one ``samuel:
    warning:`` line (a sensor spec key that is ignored...), any other as ``shown`` does."""
    def show(message: Warning | str, category: type[Warning], filename: str, lineno: int,
             file: Any = None, line: str | None = None) -> None:
        if issubclass(category, SamuelWarning):
            print(f"samuel: warning: {message}", file=sys.stderr)
        else:
            shown(message, category, filename, lineno, file, line)
    return show


_PROGRAM: list[bool] = [False]
"""Whether ``main`` runs as the program (``argv`` None: the command line), not called
from Python with its arguments."""


def _ending() -> None:
    """The program ends after a stop: further Ctrl-Cs (a key held, ``timeout -s INT``'s
    second to the process group) are ignored, or one arriving during the interpreter's
    exit killed it (status -2, not 130). ``main([...])`` from Python leaves the handlers
    as they were."""
    if _PROGRAM[0] and threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)


def main(argv: list[str] | None = None) -> int:
    one_blas_thread()  # before numpy loads: see samuel.run.backends
    parser = build_parser()
    args, extra = parser.parse_known_args(argv)
    if extra:  # named with the subcommand's help, where its options are listed
        parser.error(f"unrecognized arguments: {' '.join(extra)}", f"samuel {args.command}")
    if getattr(args, "sensors", None):  # --sensors FILE is --set sensors=FILE
        args.options.append(f"sensors={args.sensors}")
    old_term = signal.signal(signal.SIGTERM, _on_sigterm)
    _PROGRAM[0] = argv is None
    shown = warnings.showwarning
    warnings.showwarning = _warning_printer(shown)
    try:
        with warnings.catch_warnings():  # samuel's own each call, not once a process
            warnings.simplefilter("always", SamuelWarning)
            return COMMANDS[args.command](args)
    except _Terminated:
        _ending()
        print(_stopped("terminated"), file=sys.stderr)
        return 128 + signal.SIGTERM
    except BrokenPipeError:  # the reader went away (samuel domains | head): no message
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1
    except EvaluationError as err:
        print(f"samuel: error: {err}", file=sys.stderr)
        return 1
    except SamuelError as err:
        print(f"samuel: error: {err}", file=sys.stderr)
        return EXIT_USAGE
    except OSError as err:
        where = f" {err.filename}" if getattr(err, "filename", None) else ""
        why = err.strerror or str(err)
        if isinstance(err, FileExistsError):  # mkdir where a file is
            why = "it is a file, not a folder"
        elif isinstance(err, NotADirectoryError):
            why = "a part of the path is a file, not a folder"
        print(f"samuel: error: cannot use{where}: {why}", file=sys.stderr)
        return EXIT_USAGE
    except MemoryError:
        print("samuel: error: out of memory (fewer episodes, a smaller population or fewer "
              "workers need less)", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        _ending()
        print(_stopped("interrupted"), file=sys.stderr)
        return 130
    finally:
        _RUNNING.clear()
        signal.signal(signal.SIGTERM, old_term)
        warnings.showwarning = shown


if __name__ == "__main__":
    sys.exit(main())
