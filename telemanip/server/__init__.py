"""The engine served: its open API to programs, its own process beside the viewer, and the headless server.

:class:`ApiServer` (Zenoh, CRTK-named keys, docs/api.md) runs in the control loop's thread beside a
session; :mod:`~telemanip.server.engine_process` runs the session, its API and its session log in a
process of their own, which the viewer drives through :class:`RemoteSession`;
:func:`~telemanip.server.headless_server.serve_headless` is ``telemanip serve --headless``. Who may take
control beyond loopback: :class:`AccessToken`. Uses the engine; no viser import.
"""

from telemanip.server.access import AccessToken, is_loopback
from telemanip.server.api_server import DEFAULT_WATCHDOG_S, ApiServer
from telemanip.server.engine_process import EngineSettings, start_engine
from telemanip.server.remote_session import EngineUnavailableError, RemoteSession

__all__ = [
    "DEFAULT_WATCHDOG_S",
    "AccessToken",
    "ApiServer",
    "EngineSettings",
    "EngineUnavailableError",
    "RemoteSession",
    "is_loopback",
    "start_engine",
]
