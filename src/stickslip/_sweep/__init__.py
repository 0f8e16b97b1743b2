"""The sweep engine: tasks over grids on processes or Dask, journaled and resumable; knows nothing
of motors. ``tasks`` (ids, grids, results), ``folder`` (journal, request record, lock),
``engine`` (settings and running; the names of both others too).
"""

__all__: list[str] = []
