"""Parameter sweeps: a grid of scenario overrides, run in parallel, one table.

- :mod:`~mrisim.experiments.sweep.spec`: the sweep file, its grid points and each
  point's scenario;
- :mod:`~mrisim.experiments.sweep.run`: the table (resumable, one row per point
  and estimator) and :func:`run_sweep`, through the one runner.
"""

from mrisim.experiments.sweep.run import (
    HYBRID_TABLE_COLUMNS,
    NOISE_FLOOR_COLUMN,
    TABLE_COLUMNS,
    SweepExperiment,
    SweepOutcome,
    SweepRow,
    point_rows,
    read_table,
    run_sweep,
    table_columns,
)
from mrisim.experiments.sweep.spec import (
    SweepSpec,
    apply_override,
    grid_points,
    load_sweep,
    point_hash,
    point_scenario,
)

__all__ = [
    "SweepSpec",
    "SweepOutcome",
    "SweepExperiment",
    "SweepRow",
    "point_rows",
    "load_sweep",
    "grid_points",
    "apply_override",
    "point_hash",
    "point_scenario",
    "read_table",
    "run_sweep",
    "TABLE_COLUMNS",
    "HYBRID_TABLE_COLUMNS",
    "NOISE_FLOOR_COLUMN",
    "table_columns",
]
