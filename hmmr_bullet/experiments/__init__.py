"""Experiments that combine scenario, model, rollout, metrics and robot into result rows:
reproduce, sweep, sim, the table's jobs and their statistics (the paper's constants live in
:mod:`hmmr_bullet.experiments.paper`)."""
