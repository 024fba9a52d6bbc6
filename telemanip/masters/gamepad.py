"""A gamepad as a master, through pygame's joystick module.

Axes of an XInput-style pad as pygame numbers them: 0 left stick right, 1 left stick down,
3 right stick right, 4 right stick down; :func:`reading_of` maps the left stick to right/up in
the picture, the right stick's vertical to insert (push up: in) and its horizontal to twist;
button 4 (left shoulder) is the clutch, button 5 (right shoulder) the roll.
"""

from telemanip.masters.spacemouse import DeviceMissingError

#: What ``telemanip master gamepad`` looks for.
LOOKED_FOR = "a gamepad or joystick (through pygame)"
#: pygame's axis and button numbers used.
AXIS_RIGHT, AXIS_DOWN, AXIS_TWIST, AXIS_INSERT_DOWN = 0, 1, 3, 4
BUTTON_CLUTCH, BUTTON_ROLL = 4, 5


def reading_of(axes: list[float], buttons: list[bool]):
    """Raw axis values and button states (as pygame returns them) as a :class:`DeviceReading`."""
    from telemanip.masters.rate_control import DeviceReading

    def axis(index: int) -> float:
        return float(axes[index]) if index < len(axes) else 0.0

    def button(index: int) -> bool:
        return bool(buttons[index]) if index < len(buttons) else False

    return DeviceReading(
        right=axis(AXIS_RIGHT),
        up=-axis(AXIS_DOWN),
        forward=-axis(AXIS_INSERT_DOWN),
        twist=axis(AXIS_TWIST),
        clutch=button(BUTTON_CLUTCH),
        roll=button(BUTTON_ROLL),
    )


def open_gamepad():
    """A function that reads the first gamepad now, or :class:`DeviceMissingError`."""
    try:
        import os

        os.environ.setdefault("SDL_VIDEODRIVER", "dummy")  # no window is opened
        import pygame
    except ImportError:
        raise DeviceMissingError(
            f"looked for {LOOKED_FOR}: pygame is not installed (pip install 'telemanip[masters]')"
        ) from None
    pygame.init()
    pygame.joystick.init()
    if pygame.joystick.get_count() == 0:
        raise DeviceMissingError(f"looked for {LOOKED_FOR}: none is attached")
    pad = pygame.joystick.Joystick(0)
    pad.init()

    def read():
        pygame.event.pump()
        return reading_of(
            [pad.get_axis(i) for i in range(pad.get_numaxes())],
            [pad.get_button(i) for i in range(pad.get_numbuttons())],
        )

    return read
