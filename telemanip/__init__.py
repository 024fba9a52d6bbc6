"""telemanip: a PUMA 560 endoscope telemanipulator simulator (the library; no viser import).

Layers, lowest first; a module imports only from its own layer or the ones below
(``tests/test_layers.py`` guards this):

* :mod:`telemanip.errors`: the one exception family, used everywhere.
* :mod:`telemanip.model`: the robot, its drive data, the endoscope, geometry, trocar kinematics.
* :mod:`telemanip.sim`: the plant, disturbances, trajectories, references, metrics.
* :mod:`telemanip.controllers`: the control laws and their fuzzy engine.
* :mod:`telemanip.loop`: the :class:`~telemanip.loop.Simulation` that joins law and plant.
* :mod:`telemanip.teleop` and :mod:`telemanip.studies`: the live session behind the app,
  and headless experiments; neither imports the other.
* :mod:`telemanip.cli`: the ``telemanip`` command. The viser app (``app/``) sits on top.
"""
