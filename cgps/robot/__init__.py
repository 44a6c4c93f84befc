"""The robot's learning: behaviours, SELECT ACTION, tasks and measures, the on-line controller, experiments, reports."""
