"""The Master tab: the clutch, the motion scale, *Handle to tip* and the tremor filter and its cutoff."""

TITLE = "Master"

WHAT = {
    "clutch": "use the clutch",
    "scale": "change the motion scale",
    "tremor": "change the tremor filter",
    "cutoff": "change the tremor filter",
    "to_tip": "move the handle",
}


def build(panel, values: dict) -> None:
    """The tab's widgets in ``panel``."""
    gui = panel.gui
    panel.input(
        "clutch",
        gui.add_checkbox("Clutch", values["clutch"], hint="while on, the handle moves freely and the tip holds"),
    )
    panel.number("scale", "Motion scale [-]", values["scale"], default=0.2, accepts="0.1-1")
    panel.button("to_tip", gui.add_button("Handle to tip", hint="put the handle back on the tip"))
    panel.input(
        "tremor",
        gui.add_checkbox("Tremor filter", values["tremor"], hint="low-pass on the master, against 8-12 Hz tremor"),
    )
    # "Cutoff" beside "Tremor filter": one line, where "Tremor cutoff" took two
    panel.number("cutoff", "Cutoff [Hz]", values["cutoff"], default=2.0, accepts="0.05-200")


def apply(app, key: str, value) -> None:
    """Apply the clutch, the scale or the tremor filter."""
    session = app.session
    if key == "clutch":
        session.set_clutch(bool(value))
    elif key == "scale":
        session.set_scale(float(value))
    elif key == "tremor":
        session.set_tremor_filter(bool(value), float(app.values["cutoff"]))
    elif key == "cutoff":
        session.set_tremor_filter(bool(app.values["tremor"]), float(value))


def press(app, key: str, panel) -> None:
    """*Handle to tip*: the handle back on the tip (the mapping re-anchors there)."""
    if key == "to_tip":
        app.scene.handle.position = app.session.handle_to_tip()
