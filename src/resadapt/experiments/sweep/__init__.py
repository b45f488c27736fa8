"""Sweeps: a TOML spec, a grid of cells, one results table that survives interruption.

A spec names a robot, controllers, optional scenarios, seeds, a duration and a ``[grid]`` of
``--set`` keys (cartesian product), plus optional fixed ``[set]`` overrides::

    name = "quadruped-payload"          # optional; default: the file name
    robot = "quadruped"
    controllers = ["nominal", "residual"]   # default: both
    scenarios = ["no-payload"]          # optional; default: the robot's default scenario
    seeds = [0, 1]                      # default: [0]
    duration = 10.0                     # optional; default: each scenario's own length
    address = "ray://head:10001"        # optional; Ray cluster for --executor ray
    [set]                               # optional; the same for every cell
    torque_limit = "inf"
    [grid]
    "payload.mass" = [0, 4, 8, 12, 16, 20]

Distinct perturbations that are not a product (held-out tests) are ``[cases.NAME]`` tables of
``--set`` keys, crossed with scenarios, grid, controllers and seeds; the table gets a ``case``
column (before the grid keys)::

    [cases.femurs3x]
    "mass_scale.left_femur" = 3
    "mass_scale.right_femur" = 3
    [cases."friction0.5"]               # quote a name with a dot (TOML would nest it)
    friction = 0.5

The whole spec is validated before anything runs: every cell's config is resolved exactly as
``resadapt run`` would, and any bad key or value is one ConfigError naming it.

Every cell has a stable id (a hash of robot, controller, scenario, overrides, seed, duration), its
own run folder ``cells/<cell_id>/`` and one row in ``results.csv``, appended and fsynced the
moment the cell finishes. Restarting a sweep on the same folder (``--out``) skips every cell with
a row (``ok`` or ``failed``) and re-runs every cell without one. A cell that raises is a
``failed`` row carrying the error (traceback in ``cells/<cell_id>/error.txt``); the sweep goes on.
While a sweep runs, rows are in completion order; when every cell has a row the table is
rewritten atomically in cell order, so the same spec gives the same table with either executor
(apart from the timing columns). With Ray the workers may be other machines: each cell's folder
is written on its worker into a scratch directory and shipped back with the result, and the
driver writes it under ``cells/`` (every node needs resadapt installed, not a shared disk).

The package: :mod:`.spec` reads and validates a spec into cells, :mod:`.executors` runs cells
(serially, in a process pool, or as Ray tasks), :mod:`.run` is the sweep itself (the results
table, resuming, the ``resadapt sweep`` command).
"""

from resadapt.experiments.sweep.executors import (
    MAX_POOL_CRASHES,
    RAY_HINT,
    OnResult,
    run_cell,
    store_files,
)
from resadapt.experiments.sweep.run import (
    MANIFEST,
    TABLE,
    SweepResult,
    default_sweep_dir,
    run_sweep,
    run_sweep_command,
    table_header,
)
from resadapt.experiments.sweep.spec import (
    SPEC_KEYS,
    TIMING_COLUMNS,
    Cell,
    SweepSpec,
    SweepSpecError,
    cell_id,
    load_spec,
    parse_spec,
    set_text,
)

__all__ = [
    "MANIFEST", "MAX_POOL_CRASHES", "RAY_HINT", "SPEC_KEYS", "TABLE", "TIMING_COLUMNS", "Cell",
    "OnResult", "SweepResult", "SweepSpec", "SweepSpecError", "cell_id", "default_sweep_dir",
    "load_spec", "parse_spec", "run_cell", "run_sweep", "run_sweep_command", "set_text",
    "store_files", "table_header",
]
