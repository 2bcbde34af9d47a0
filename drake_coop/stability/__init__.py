"""Stability of the sampled closed loop: Floquet multipliers, held checks, the paper's conditions."""
