"""Stability of the sampled closed loop: Floquet multipliers, held checks, the checks before a run
and their causes, the paper's conditions."""
