"""Monte Carlo campaigns: a TOML grid of rehearsals run on Dask ``distributed`` (docs/campaigns.md).

``spec`` reads and validates campaign files, ``grid`` expands cells × seeds into runs and their
``insboard rehearse`` commands, ``task`` is the worker side (one rehearsal subprocess per run),
``engine`` the Dask side, ``anees`` the consistency statistics, ``results``/``report`` the
outputs, ``run`` ties them together.
"""
