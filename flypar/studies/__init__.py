"""Many runs: Monte Carlo sweeps (processes or Dask), robustness tables, capability maps."""
