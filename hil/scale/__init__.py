"""Beyond one machine, on existing engines: SIL sweeps on a Dask cluster (dask_sweep),
HIL rigs shared as labgrid places (lab: the CAN resource and driver; places: acquiring
places and running scenarios on them). docs/scale-out.md says how to run each."""
