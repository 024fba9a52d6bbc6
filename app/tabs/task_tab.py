"""The Task tab: the camera-navigation task (start, trainer mode, its live score) and the camera's measures."""

from telemanip_app.trainer_mode import HINT as TRAINER_HINT
from telemanip_app.trainer_mode import LABEL as TRAINER_LABEL

TITLE = "Task"

WHAT = {"task": "start the task", "trainer": "switch the trainer mode"}


def build(panel, values: dict) -> None:
    """The tab's widgets in ``panel``: the task's button and score, trainer mode, the camera's measures."""
    gui = panel.gui
    panel.button(
        "task", gui.add_button("Start task", hint="camera navigation: bring each numbered target to the centre")
    )
    panel.input("trainer", gui.add_checkbox(TRAINER_LABEL, values["trainer"], hint=TRAINER_HINT))
    panel.task_text = gui.add_markdown(panel.app.task.text)
    panel.follow_text = gui.add_markdown(panel.app.follow.text)


def apply(app, key: str, value) -> None:
    """Trainer mode: the value in use is all (a click in the picture reads it, telemanip_app.trainer_mode)."""


def press(app, key: str, panel) -> None:
    """*Start task*: scored with the holder's optics; every page's button says what a press does now."""
    if key == "task":
        app.task.set_optics(app.holder_optics())
        app.task.start()
        app.log("info", "task", "camera-navigation task started")
        for other in list(app.panels.values()):
            other.buttons["task"].label = app.task.button_label
