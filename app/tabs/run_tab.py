"""The Run tab: the scenario, *Replay a path CSV...*, the master-path recorder, the session log, pause and reset.

Nothing is written on the server: an uploaded path is read in memory and checked as
``telemanip run --path`` checks a file; the recorder and the session log end in browser downloads.
"""

import time

from telemanip.engine import SCENARIOS, parse_path_csv
from telemanip.errors import TelemanipError
from telemanip_app.session_log_download import HINT as SESSION_LOG_HINT
from telemanip_app.session_log_download import LABEL as SESSION_LOG_LABEL
from telemanip_app.session_log_download import send_session_log, size_text

TITLE = "Run"

WHAT = {
    "scenario": "change the scenario",
    "upload": "load a path",
    "record": "record",
    "session_log": "download the session log",
    "pause": "pause",
    "resume": "resume",
    "reset": "reset",
    "fault": "resume after a fault",
}

#: Largest upload the app reads [bytes]; larger files are refused before any parsing.
MAX_UPLOAD_BYTES = 2_000_000

#: The recorder's button, off and on.
RECORD_LABELS = ("Start recording the master path", "Stop and download the master path")


def build(panel, values: dict) -> None:
    """The tab's widgets in ``panel``."""
    gui = panel.gui
    panel.input(
        "scenario",
        gui.add_dropdown("Scenario", SCENARIOS, initial_value=values["scenario"], hint="path: replay an uploaded CSV"),
    )
    panel.upload = gui.add_upload_button(
        "Replay a path CSV...", mime_type=".csv,text/csv", hint="t,x,y,z [s, m], trocar frame"
    )
    panel.upload.on_upload(lambda event: panel.app.on_upload(panel, event))
    panel.button("record", gui.add_button(RECORD_LABELS[0], hint="ends in a CSV download"))
    panel.button("session_log", gui.add_button(SESSION_LOG_LABEL, hint=SESSION_LOG_HINT))
    panel.button("pause", gui.add_button("Pause"))
    panel.button("resume", gui.add_button("Resume"))
    panel.button("reset", gui.add_button("Reset to home"))
    panel.button("fault", gui.add_button("Resume after fault", color="red", visible=False))


def apply(app, key: str, value) -> None:
    """A scenario chosen in the list (a path comes by upload only)."""
    if key == "scenario":
        if value == "path":
            raise TelemanipError("to replay a path, upload its CSV with Replay a path CSV... (Run tab)")
        app.session.set_scenario(str(value))
        app.log("info", "scenario", f"scenario {value}")


def load_upload(app, panel, upload) -> str:
    """A path CSV arrived from ``panel``'s page: check it in memory, then replay it (the app checked control).

    Returns the file's name as the page shows it (quoted, at most 60 characters).
    """
    name = repr(str(upload.name)[:60])
    content = upload.content
    if len(content) > MAX_UPLOAD_BYTES:
        raise TelemanipError(
            f"file {name} is {len(content) / 1e6:.1f} MB; a path CSV may hold at most {MAX_UPLOAD_BYTES / 1e6:.0f} MB"
        )
    parse_path_csv(content, f"file {name}")  # the CLI's checks, before the engine sees it
    app.session.set_scenario("path", content.decode("utf-8"), f"file {name}")
    app.values["scenario"] = "path"
    app.show_everywhere("scenario", "path")
    app.log("info", "scenario", f"replaying the uploaded path {name}")
    return name


def press(app, key: str, panel) -> None:
    """Pause, resume, reset to home, resume after a fault, the recorder and the session log."""
    session = app.session
    if key == "pause":
        session.pause()
    elif key == "resume":
        session.resume()
    elif key == "reset":
        session.reset()
        app.scene.clear_trail()
        for name, value in (("clutch", False), ("scenario", "teleoperation")):
            app.values[name] = value
            app.show_everywhere(name, value)
        app.scene.handle.position = session.home_handle_position()
    elif key == "fault":
        session.resume_from_fault()
    elif key == "record":
        toggle_recording(app, panel)
    elif key == "session_log":
        # a long session takes seconds to write (0.4 s of CPU a minute of session here): say so at once
        writing = panel.client.add_notification("Session log", "writing the session as MCAP...", loading=True)
        try:
            data = session.session_log()
        finally:
            writing.remove()
        name = send_session_log(panel.client, data)
        app.log("info", "session_log", f"{size_text(len(data))} sent to client {panel.client_id} as {name}")


def toggle_recording(app, panel) -> None:
    """Start the recorder, or stop it and send what it holds to ``panel``'s page as a CSV."""
    if not app.recording:
        app.session.start_recording()
        app.recording = True
        show_recorder(app)
        return
    app.recording = False
    show_recorder(app)
    text = app.session.stop_recording()
    rows = text.count("\n") - 1
    name = time.strftime("master_path_%Y%m%d-%H%M%S.csv")
    panel.client.send_file_download(name, text.encode(), save_immediately=True)
    app.log("info", "recorded", f"{rows} samples sent to client {panel.client_id} as {name}")


def show_recorder(app) -> None:
    """Every page's recorder button says what a press does now."""
    for other in list(app.panels.values()):
        other.buttons["record"].label = RECORD_LABELS[int(bool(app.recording))]
