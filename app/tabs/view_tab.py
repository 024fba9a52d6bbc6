"""The View tab: the endoscope view (this page's own), its optics and picture resolution, the handle's frame,
the camera's mode (manual or auto) and the scope's roll.

What the endoscope view does to a page (the camera, the lamp, the field stop, steering in the
picture) is :class:`~telemanip_app.scope_views.ScopeViews`'s; this tab gives it the page's choices.
"""

import numpy as np

from telemanip.engine import CAMERA_MODES
from telemanip_app.picture_resolution import CHOICES as PICTURE_RESOLUTIONS

TITLE = "View"

WHAT = {
    "camera_frame": "change the handle's frame",
    "camera_mode": "change the camera mode",
    "roll_left": "roll the scope",
    "roll_right": "roll the scope",
}

#: One press of a roll button [deg].
ROLL_STEP_DEG = 15.0


def build(panel, values: dict) -> None:
    """The tab's widgets in ``panel``; the endoscope view's three go to the app's ``on_view``."""
    gui = panel.gui
    # the camera is each page's own: a watcher may look out of the endoscope too
    # no hint: its tooltip, over the row above, covered the View tab right after the tick
    panel.endoscope = gui.add_checkbox("Endoscope view", False)
    panel.optics = gui.add_dropdown("Optics", ("0 deg", "30 deg"), initial_value="0 deg")
    panel.resolution = gui.add_dropdown(
        "Picture resolution",
        PICTURE_RESOLUTIONS,
        initial_value=PICTURE_RESOLUTIONS[0],
        hint="this page's render scale; auto: full on a GPU; where the browser draws WebGL in software "
        "1/4 for the scope's picture (5-6 frames/s there instead of 1.3) and 1/2 for the room",
    )
    for widget in (panel.endoscope, panel.optics, panel.resolution):
        widget.on_update(lambda event: panel.app.on_view(panel, event))
    panel.input(
        "camera_frame",
        gui.add_checkbox(
            "Handle moves the picture",
            values["camera_frame"],
            hint="camera-frame mapping (on with the endoscope view): the handle's red arrow pans the "
            "picture right, green tilts it down, blue zooms in; off: the room's axes",
        ),
    )
    panel.input(
        "camera_mode",
        gui.add_dropdown(
            "Camera",
            CAMERA_MODES,
            initial_value=values["camera_mode"],
            hint="auto: the scope follows the instruments (both in view, their midpoint centred, the "
            "horizon level); your own scope input pauses it 2 s, Release control ends it",
        ),
    )
    with gui.add_folder("Scope roll (about the shaft)"):
        panel.button("roll_left", gui.add_button("Roll -15 deg", hint="turn the scope about its shaft"))
        panel.button("roll_right", gui.add_button("Roll +15 deg", hint="turn the scope about its shaft"))


def optics_of(panel) -> float:
    """The optics angle [deg] ``panel``'s page chose."""
    return 30.0 if panel.optics.value.startswith("30") else 0.0


def apply(app, key: str, value) -> None:
    """The handle's frame (the picture's, with the holder's optics, or the room's) or the camera's mode."""
    if key == "camera_frame":
        app.session.set_camera_frame(app.holder_optics() if value else None)
        app.log("info", "mapping", "handle in the picture's frame" if value else "handle in the room's axes")
    elif key == "camera_mode":
        app.session.set_camera_mode(str(value))


def press(app, key: str, panel) -> None:
    """A roll of the scope about its shaft by :data:`ROLL_STEP_DEG`."""
    if key in ("roll_left", "roll_right"):
        app.session.roll_by(np.radians(ROLL_STEP_DEG if key == "roll_right" else -ROLL_STEP_DEG))  # a planned turn
