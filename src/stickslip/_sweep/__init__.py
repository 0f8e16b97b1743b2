"""The sweep engine: tasks over grids on processes or Dask, journaled and resumable; knows nothing
of motors.
"""
