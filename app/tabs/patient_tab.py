"""The Patient tab: the virtual fixture and its margin, and the telesurgery link in both directions."""

from telemanip.errors import ConfigurationError
from telemanip.sim import LinkSettings

TITLE = "Patient"

#: The telesurgery link's fields by direction: master-to-robot ("m_") and robot-to-display ("d_").
LINK_KEYS = ("latency", "jitter", "loss")

#: The link's fields: key, label, default, the values accepted.
LINK_FIELDS = (
    ("m_latency", "Master-to-robot delay [ms]", 0.0, "0-500"),
    ("m_jitter", "Master-to-robot jitter [ms]", 0.0, "0-500"),
    ("m_loss", "Master-to-robot loss [%]", 0.0, "0-99"),
    ("d_latency", "Robot-to-display delay [ms]", 0.0, "0-500"),
    ("d_jitter", "Robot-to-display jitter [ms]", 0.0, "0-500"),
    ("d_loss", "Robot-to-display loss [%]", 0.0, "0-99"),
)

WHAT = {
    "fixture": "switch the virtual fixture",
    "margin": "change the fixture margin",
    **{key: "change the telesurgery link" for key, *_ in LINK_FIELDS},
}


def build(panel, values: dict) -> None:
    """The tab's widgets in ``panel``."""
    gui = panel.gui
    panel.input(
        "fixture",
        gui.add_checkbox("Virtual fixture", values["fixture"], hint="keep the tip target the margin away from tissue"),
    )
    panel.number("margin", "Fixture margin [mm]", values["margin"], default=5.0, accepts="0-30")
    # telesurgery: the two directions of the network between surgeon and robot
    with gui.add_folder("Telesurgery link (Enter applies)"):
        for key, label, default, accepts in LINK_FIELDS:
            panel.number(key, label, values[key], default=default, accepts=accepts)


def apply(app, key: str, value) -> None:
    """The fixture on or off, its margin [mm], or one field of a link [ms or %]."""
    if key == "fixture":
        app.session.set_fixture(bool(value), float(app.values["margin"]) / 1e3)
    elif key == "margin":
        app.session.set_fixture(bool(app.values["fixture"]), float(value) / 1e3)
    else:
        set_link(app, key, float(value))


def set_link(app, key: str, value: float) -> None:
    """One field of a telesurgery link [ms or %]: the whole direction is checked and set."""
    direction = key[:2]
    numbers = {k: float(app.values[direction + k]) for k in LINK_KEYS}
    numbers[key[2:]] = value
    if not 0.0 <= numbers["loss"] < 100.0:  # said in the field's unit, before LinkSettings says it as a fraction
        raise ConfigurationError(f"packet loss {numbers['loss']:g} % must lie in [0, 100) %")
    latency, jitter, loss = numbers["latency"] / 1e3, numbers["jitter"] / 1e3, numbers["loss"] / 100.0
    if direction == "m_":
        app.session.set_master_link(latency, jitter, loss)
    else:
        app.display.set_link(LinkSettings(latency, jitter, loss))  # checks the ranges
        app.log(
            "info",
            "link",
            f"robot-to-display link {numbers['latency']:g} ms +- {numbers['jitter']:g} ms, loss {numbers['loss']:g} %",
        )


def press(app, key: str, panel) -> None:
    """The tab has no buttons."""
