"""Stability of the sampled closed loop: Floquet multipliers, holds, causes, the paper's
conditions."""
