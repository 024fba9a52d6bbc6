"""The viser browser application (``telemanip serve``); built on the library in ``telemanip``.

Filled by the browser-app issue: it reads snapshots from and writes commands to a running
:class:`telemanip.loop.simulation.Simulation`, and is the only place that imports viser.
"""
