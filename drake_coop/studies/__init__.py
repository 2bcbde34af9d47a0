"""Studies of many runs: controllers compared, and parameter sweeps on Dask."""
