"""Real flights as processes: one mode (``qball-ftc run``) or a campaign of many.

Each flight is ``qball-sitl`` and ``qball-companion`` over loopback UDP on free ports;
this room starts, pins and reaps them, and sweeps campaigns over a pool or Dask.
"""
