"""Studies over many runs: parameter sweeps on Dask, robustness, region of attraction."""
