"""Domains: the world models SAMUEL learns in, found by name through a registry."""

from __future__ import annotations

import importlib
from typing import Any

from samuel.domains.base import Domain, Option
from samuel.errors import DomainError, did_you_mean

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


def domain_class(name: str) -> type[Domain]:
    if name.startswith(GYM_PREFIX):
        from samuel.domains.gym_domain import GymDomain

        return GymDomain.for_env(name[len(GYM_PREFIX):])
    if name not in REGISTRY:
        raise DomainError(f"unknown domain {name!r}{did_you_mean(name, list(REGISTRY))} "
                          f"(domains: {', '.join(REGISTRY)}, or gym:ENV_ID for a "
                          "Gymnasium environment)")
    module, cls = REGISTRY[name].split(":")
    return getattr(importlib.import_module(module), cls)


def make(name: str, **options: Any) -> Domain:
    """A domain by name with options (``make("auv", mines=50)``)."""
    return domain_class(name)(**options)


def names() -> list[str]:
    return list(REGISTRY)


__all__ = ["Domain", "Option", "REGISTRY", "domain_class", "make", "names"]
