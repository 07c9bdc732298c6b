"""``boresight simulate``: simulate a scenario and write its run directory (truth apart).

:func:`simulate_to_dir` runs :func:`boresight.simulation.run.simulate` and writes the files with
:func:`boresight.io.run_writer.write_run` (formats in ``docs/formats.md``).
"""

import pathlib
from collections.abc import Callable

from ..io.run_writer import check_run_dir, write_run
from ..simulation.run import simulate
from ..simulation.scenario import Scenario, load_scenario

__all__ = ["scenario_points", "simulate_to_dir"]


def simulate_to_dir(scenario, run_dir, seed=None, *, progress: Callable | None = None):
    """Simulate ``scenario`` and write the run directory ``run_dir``.

    Parameters
    ----------
    scenario : Scenario, path-like or str
        A parsed scenario, a scenario TOML file or a built-in name (``paper-acac``, ``paper-earth-polygon``).
    run_dir : path-like
        The run directory to write: created, or replaced as a whole if it is a simulated run
        (:func:`~boresight.io.run_writer.write_run`); anything else there is refused before the
        simulation starts.
    seed : int, optional
        Seed of every random draw (default: the scenario's).
    progress : callable, optional
        ``progress(stage, k, n)`` before each step of the simulation and before writing.

    Returns
    -------
    (SimulationResult, list of str)
        The simulation and the paths written.
    """
    check_run_dir(run_dir)
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    result = simulate(sc, seed, points=scenario_points(sc), progress=progress)
    if progress is not None:
        progress("writing", 6, 6)
    return result, write_run(result, run_dir)


def scenario_points(scenario):
    """The surveyed reference points of ``[polygon] points_csv``, or None (no pass, or points drawn).

    The file is a ``ground_points.csv`` (docs/formats.md, e.g. a previous run's), read by
    :func:`boresight.io.ground_files.read_ground_points`; a relative path is relative to the scenario
    file. The scenario's ``position_sigma_m`` governs the simulated survey error.
    """
    from ..io.ground_files import read_ground_points

    p = scenario.polygon
    if p is None or not p.points_csv:
        return None
    path = pathlib.Path(p.points_csv)
    if not path.is_absolute() and not scenario.source.startswith("builtin:"):
        path = pathlib.Path(scenario.source).parent / path
    return read_ground_points(path).points
