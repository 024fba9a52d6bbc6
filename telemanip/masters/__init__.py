"""Input devices as masters: programs on the API that drive the endoscope by rate control.

A device (:mod:`telemanip.masters.spacemouse`, :mod:`telemanip.masters.gamepad`) gives a
:class:`~telemanip.masters.rate_control.DeviceReading`; :class:`~telemanip.masters.rate_control.RateControl`
turns it into a tip velocity in the endoscope picture's axes (dead zone, 50 mm/s cap, clutch,
roll); :class:`~telemanip.masters.master_loop.MasterLoop` integrates it and streams ``servo_cp``
through :class:`telemanip.crtk.Arm`. Nothing here imports the engine.
"""

from telemanip.masters.master_loop import MasterLoop
from telemanip.masters.rate_control import DeviceReading, RateControl

__all__ = ["DeviceReading", "MasterLoop", "RateControl"]
