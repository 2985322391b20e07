"""samuel: learn readable IF-THEN reactive rules for autonomous vehicles with a genetic algorithm.

A modern implementation of SAMUEL (Schultz & Grefenstette, "Using a genetic algorithm to
learn behaviors for autonomous vehicles").
"""

__version__ = "0.1.0"
__all__ = ["Policy", "__version__"]


def __getattr__(name: str):
    """Lazy exports: ``samuel.Policy`` (a plan as a policy) without importing it up front."""
    if name == "Policy":
        from samuel.policy import Policy

        return Policy
    raise AttributeError(f"module 'samuel' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), "Policy"])
