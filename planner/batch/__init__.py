"""Batches on Dask: task lists and sweeps, the worker, results CSV, driver and summary."""
