"""The autonomous camera: a client of the API that keeps both instruments in the scope's picture.

:mod:`telemanip.autocamera.rule` is the rule (the dVRK autocamera's, with the changes it names);
:mod:`telemanip.autocamera.api_client` runs it over the API, reading ``PSM1``/``PSM2``
``measured_cp`` and commanding ``ECM`` ``servo_cp``. Like the masters, it imports nothing of
the engine; the engine runs the same rule in its own loop (``telemanip.engine.camera_modes``).
"""

from telemanip.autocamera.rule import AutoCamera, AutoCameraSettings, CameraCommand

__all__ = ["AutoCamera", "AutoCameraSettings", "CameraCommand"]
