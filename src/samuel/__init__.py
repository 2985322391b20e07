"""samuel: learn readable IF-THEN reactive rules for autonomous vehicles with a genetic algorithm.

A modern implementation of SAMUEL (Schultz & Grefenstette, "Using a genetic algorithm to
learn behaviors for autonomous vehicles").
"""

__version__ = "0.1.0"
