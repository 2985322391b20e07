"""Pictures: learning curves, trajectories, episode animations."""
