"""Domains: the world models SAMUEL learns in, found by name through a registry."""

from __future__ import annotations

import importlib
import importlib.metadata
import json
from typing import Any

from samuel.domains.base import Domain, Option
from samuel.errors import DomainError, did_you_mean, one_line

REGISTRY: dict[str, str] = {
    "reach": "samuel.domains.reach:ReachDomain",
    "auv": "samuel.domains.auv:AUVDomain",
    "evasion": "samuel.domains.evasion:EvasionDomain",
    "dogfight": "samuel.domains.dogfight:DogfightDomain",
    "tracking": "samuel.domains.tracking:TrackingDomain",
}
"""Domain name -> ``module:Class``; imported only when used."""


GYM_PREFIX = "gym:"
"""``gym:ENV_ID`` names any Gymnasium environment (``samuel.domains.gym_domain``)."""

ENTRY_POINTS = "samuel.domains"
"""The entry-point group of installed packages' domains (docs/domains.md): name ->
``module:Class``, the name being the class's ``name``."""


def plugins() -> dict[str, Any]:
    """Installed packages' domains by name (their entry points, not yet loaded); a name
    that is built in or starts with ``gym:`` stays the built-in one."""
    found = {}
    try:
        eps = importlib.metadata.entry_points(group=ENTRY_POINTS)
    except Exception:  # another package's malformed metadata: no plugins, not a crash
        return found
    for ep in eps:
        if ep.name not in REGISTRY and not ep.name.startswith(GYM_PREFIX):
            found.setdefault(ep.name, ep)
    return found


def _plugin_class(name: str, ep: Any) -> type[Domain]:
    where = f"domain {name!r} (entry point {ep.value!r} in group {ENTRY_POINTS!r})"
    try:
        cls = ep.load()
    except Exception as e:  # the package's own import error, said in one line
        raise DomainError(f"{where} cannot be loaded: {one_line(e)}") from None
    if not (isinstance(cls, type) and issubclass(cls, Domain)):
        raise DomainError(f"{where} is not a samuel.domains.Domain subclass")
    if cls.name != name:
        raise DomainError(f"{where}: its class is named {cls.name!r}; a run records the "
                          "name to find the domain again, so the entry point must be "
                          f"named {cls.name!r}")
    return cls


def domain_class(name: str) -> type[Domain]:
    if name.startswith(GYM_PREFIX):
        from samuel.domains.gym_domain import GymDomain

        return GymDomain.for_env(name[len(GYM_PREFIX):])
    if name not in REGISTRY:
        found = plugins()
        if name in found:
            return _plugin_class(name, found[name])
        known = [*REGISTRY, *found]
        raise DomainError(f"unknown domain {name!r}{did_you_mean(name, known)} "
                          f"(domains: {', '.join(known)}, or gym:ENV_ID for a "
                          "Gymnasium environment)")
    module, cls = REGISTRY[name].split(":")
    return getattr(importlib.import_module(module), cls)


def make(name: str, **options: Any) -> Domain:
    """A domain by name with options (``make("auv", mines=50)``); an installed package's
    domain that fails to set up is one ``DomainError``, its own error in one line."""
    cls = domain_class(name)
    if name in REGISTRY or name.startswith(GYM_PREFIX):
        return cls(**options)
    try:
        domain = cls(**options)
    except DomainError:
        raise
    except Exception as e:
        raise DomainError(f"domain {name!r} (from the entry points of group "
                          f"{ENTRY_POINTS!r}) failed to set up: {one_line(e)}") from None
    key = (cls, json.dumps(domain.options, sort_keys=True, default=str))
    compiled = getattr(domain, "episode_loop", "compiled") == "compiled"
    if compiled and key not in _CHECKED:  # once per domain and options: a few episodes
        from samuel.domains.check import check_world

        check_world(domain)
        _CHECKED.add(key)
    return domain


def make_to_read(name: str, **options: Any) -> Domain:
    """``make``, for reading plans and deciding with them: a Gymnasium domain without a
    return range (which maps returns to payoffs, in 0 .. 1 whatever the range) gets a
    stand-in one, which neither needs, and success levels in it (a reward_threshold of
    200 is above a stand-in return_hi of 1)."""
    from samuel.domains.gym_domain import ReturnRangeMissing

    try:
        return make(name, **options)
    except ReturnRangeMissing:
        return make(name, **{**options, "return_lo": 0, "return_hi": 1, "success": 1,
                             "train_success": 1})


_CHECKED: set[tuple[type, str]] = set()


def names() -> list[str]:
    """The built-in domains, then the installed packages' (``plugins``)."""
    return [*REGISTRY, *plugins()]


__all__ = ["Domain", "Option", "REGISTRY", "domain_class", "make", "names", "plugins"]
