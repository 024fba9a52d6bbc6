"""telemanip: a PUMA 560 endoscope telemanipulator simulator (the library; no viser import).

Layers, lowest first; a module imports only from its own layer or the ones below
(``tests/test_layers.py`` guards this):

* :mod:`telemanip.errors`: the one exception family, used everywhere; :mod:`telemanip.crtk`: the
  API's protocol and client, which imports nothing of the engine.
* :mod:`telemanip.model`: the robot, its drive data, the endoscope, geometry, trocar kinematics.
* :mod:`telemanip.sim`: the plant, the servo loop, disturbances, trajectories, references, metrics.
* :mod:`telemanip.controllers`: the control laws, their estimators and fuzzy engine.
* :mod:`telemanip.loop`: the :class:`~telemanip.loop.Simulation` that joins law and plant; the logs.
* :mod:`telemanip.engine`: the live session behind the app and the API (reference pipeline,
  safety, who holds control, the patient).
* :mod:`telemanip.server` and :mod:`telemanip.tasks`: the engine served (its API, its process,
  headless) and the tasks with their scores; neither imports the other.
* :mod:`telemanip.studies`: comparisons, sweeps and benchmarks over all of the above.
* :mod:`telemanip.cli`: the ``telemanip`` command. The viser app (``app/``) sits on top.

docs/architecture.md draws the rooms, one step's data flow, and where a new law, arm, task or
API key goes.
"""
