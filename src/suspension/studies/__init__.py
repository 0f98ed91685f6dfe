"""Studies at scale: study files (grid, Monte Carlo), chunked resumable sweeps on a
process pool or Dask."""
