"""A 3Dconnexion SpaceMouse as a master, through pyspacemouse (raw HID: no vendor driver).

pyspacemouse's state has ``x``, ``y``, ``z`` (push right, forward, up), ``roll``, ``pitch``,
``yaw`` in [-1, 1] and ``buttons``; :func:`reading_of` maps it: right -> right, up -> up the
picture, forward (away from the user) -> insert, yaw -> twist; the left button is the clutch,
the right one the roll. On Linux the device needs a udev rule making its hidraw node readable.
"""

from telemanip.masters.rate_control import DeviceReading

#: What ``telemanip master spacemouse`` looks for, named in its message when none is found.
LOOKED_FOR = "a 3Dconnexion SpaceMouse (HID, through pyspacemouse)"


class DeviceMissingError(RuntimeError):
    """No device of the kind asked for (the message names what was looked for)."""


def reading_of(state) -> DeviceReading:
    """A pyspacemouse state as a :class:`DeviceReading` (clutch: button 0, roll: button 1)."""
    buttons = list(getattr(state, "buttons", None) or getattr(state, "button", None) or [])
    return DeviceReading(
        right=float(state.x),
        up=float(state.z),
        forward=float(state.y),
        twist=float(state.yaw),
        clutch=bool(buttons[0]) if len(buttons) > 0 else False,
        roll=bool(buttons[1]) if len(buttons) > 1 else False,
    )


def open_spacemouse():
    """A function that reads the SpaceMouse now, or :class:`DeviceMissingError`."""
    try:
        import pyspacemouse
    except ImportError:
        raise DeviceMissingError(
            f"looked for {LOOKED_FOR}: pyspacemouse is not installed (pip install 'telemanip[masters]')"
        ) from None
    try:
        opened = pyspacemouse.open()
    except Exception as error:  # noqa: BLE001 - hidapi raises its own kinds
        raise DeviceMissingError(f"looked for {LOOKED_FOR}: none could be opened ({error})") from None
    if not opened:
        raise DeviceMissingError(f"looked for {LOOKED_FOR}: none is attached (or its hidraw node is not readable)")
    read = opened.read if hasattr(opened, "read") else pyspacemouse.read  # a device object, or the module's own
    return lambda: reading_of(read())
