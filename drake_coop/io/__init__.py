"""Result folders written so that no data is lost, and the figures drawn from a run."""
