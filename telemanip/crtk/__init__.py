"""The open API's protocol and its Python client (docs/api.md).

CRTK-named Zenoh keys (:mod:`telemanip.crtk.keys`), their JSON payloads
(:mod:`telemanip.crtk.messages`), the Zenoh configurations (:mod:`telemanip.crtk.zenoh_config`)
and :class:`Arm`, a client with dVRK's ``crtk_python_client`` method names. Nothing here imports
the engine: the engine's server imports this protocol, and any program can drive the arm with it.
"""

from telemanip.crtk.client import Arm, CrtkError, MoveHandle

__all__ = ["Arm", "CrtkError", "MoveHandle"]
