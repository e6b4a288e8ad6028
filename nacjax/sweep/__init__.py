"""Sweeps: a grid over a scenario's fields, as few compiled programs as possible.

    nacjax sweep --scenario baxter-exp2 --grid grid.json --out results/sweep-exp2

``grid.json`` maps config field names to lists of values; the grid is their
product. Every traced field (update period, payload, gains, seeds, …) is a batch
axis of one program: the grid points are stacked and run under ``vmap`` in
chunks of ``--chunk`` points, each chunk's batch axis sharded over every local
device (a 1-D ``jax.sharding.Mesh``, ``NamedSharding``). Points that differ in a
static field (horizon, buffer size, update steps) form separate groups, one
program each; ``summary.json`` counts them.

Several hosts: start the same command on each with ``--distributed`` (and
``--coordinator``, ``--num-processes``, ``--process-id`` unless the cluster sets
them); process ``p`` runs every ``P``-th chunk on its own devices and process 0
gathers the rows and writes the results.

Nothing is lost on interruption: each finished chunk is written atomically
under ``DIR/chunks/``; ``--resume`` reruns only the missing ones (the grid and
base config must be the ones the directory was started with), and a lock file
refuses a second sweep into the same directory.
"""

from nacjax.sweep.grid import SweepError, grid_points, load_grid, point_config
from nacjax.sweep.run import run_sweep

__all__ = ["SweepError", "grid_points", "load_grid", "point_config", "run_sweep"]
