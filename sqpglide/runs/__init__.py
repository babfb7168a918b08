"""Runs of the reproduction and of sweeps: one configuration, shared runners, one record store.

* :mod:`.config`: :class:`RunConfig`, read once from the command line and validated;
* :mod:`.runners`: the runs by name (uncontrolled flight, CVP grids, collocation, guidance),
  each ``runner(airframe, scenario, config, progress) -> Outcome``;
* :mod:`.store`: :class:`RunStore`, one JSON record (and an ``.npz`` of arrays) per finished run,
  written atomically;
* :mod:`.writers`: tables, ``reproduce.json`` and figures regenerated from the store;
* :mod:`.sweep`: a list or grid of tasks on Dask distributed into the same kind of store.
"""
