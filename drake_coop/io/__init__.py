"""Result folders written so that no data is lost, read back (:mod:`~drake_coop.io.runs`), and
the figures drawn from a run."""
