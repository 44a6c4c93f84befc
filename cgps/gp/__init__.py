"""The GP engine: variation, populations and their steady-state tournaments, batch fitting, checkpoints."""
