"""Sweeps: many runs over scenario keys, on a process pool or Dask, recorded row by row.

``spec`` (the sweep file -> validated points) -> ``worker`` (one point -> one row, on any
machine) -> ``engine`` (executors, skip/resume, durable rows) -> ``results`` (results.jsonl,
Parquet/CSV) -> ``report`` (maps and report.md).  Built-in sweep files: ``mjslew/sweeps/``.
"""
