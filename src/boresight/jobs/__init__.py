"""The jobs: read inputs, run the estimators, write outputs — no argument parsing, no printing.

Each job is one function returning a frozen result dataclass (warnings in the result):
:func:`~boresight.jobs.simulate.simulate_to_dir` (``boresight simulate``),
:func:`~boresight.jobs.calibrate.calibrate_run` (``calibrate``), :func:`~boresight.jobs.refine.refine_run`
(``refine``), :func:`~boresight.jobs.reconstruct.reconstruct_run` (``reconstruct``),
:func:`~boresight.jobs.demo.run_demo` (``demo``) and :func:`~boresight.jobs.showcase.run_showcase`
(``showcase``). The command line (:mod:`boresight.cli`) parses arguments, reports progress and prints.

The calibration and the reconstruction also take their inputs in memory (``docs/api.md``):
:func:`~boresight.jobs.calibrate.calibrate` and :func:`~boresight.jobs.reconstruct.reconstruct` on the
arrays of :mod:`boresight.jobs.inputs` (:func:`~boresight.jobs.inputs.load_run` reads a run directory
into them), writing nothing unless asked. Every result is immutable: read-only arrays, read-only dicts
and lists, frozen dataclasses (:mod:`boresight.jobs._frozen`).
"""
