"""``reel debug``: exact re-simulation, policies against recorded steps, branches, a terminal stepper."""
