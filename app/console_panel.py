"""One page's panel: its own widgets, editable for the control holder and read-only for a watcher.

viser's shared GUI shows the same widget, enabled or not, to every page. Each page gets
its own copy of the settings panel instead, so a watcher's copy can be disabled while the
holder's is live. The app keeps the values in use and shows them in every copy; the
panel only forwards what its page does (:class:`telemanip_app.telemanip_app.TelemanipApp` decides).

Layout, top to bottom, for a 1280 x 800 window: the control strip (who holds control,
*Take control*), the shared status and the chart tabs (see :mod:`telemanip_app.live_plots`), a note
line for refusals, then the settings in tabs: Master, Law, Plant, Run, View (endoscope view,
optics, camera-frame mapping, scope roll), Patient (virtual fixture, telesurgery latency)
and Task (the camera-navigation task).
"""

from collections.abc import Callable
from typing import Protocol

import numpy as np
import viser

from telemanip.controllers import CONTROLLERS, Gain
from telemanip.sim import DISTURBANCE_KINDS, SERVO_PROFILES
from telemanip.teleop import CAMERA_MODES, FEEDBACK_GAINS, SCENARIOS
from telemanip_app.fixed_box import fixed_box, inline_markdown
from telemanip_app.number_field import NumberField, format_number
from telemanip_app.picture_resolution import CHOICES as PICTURE_RESOLUTIONS
from telemanip_app.session_log_download import HINT as SESSION_LOG_HINT
from telemanip_app.session_log_download import LABEL as SESSION_LOG_LABEL
from telemanip_app.trainer_mode import HINT as TRAINER_HINT
from telemanip_app.trainer_mode import LABEL as TRAINER_LABEL


class PanelCallbacks(Protocol):
    """What a panel forwards its page's events to (the app: :class:`telemanip_app.telemanip_app.TelemanipApp`).

    Each receives the panel the event came from; the app decides what the event may do.
    """

    def on_take(self, panel: "ConsolePanel", event) -> None:
        """*Take control* pressed."""

    def on_release(self, panel: "ConsolePanel", event) -> None:
        """*Release control* pressed."""

    def on_upload(self, panel: "ConsolePanel", event) -> None:
        """A master path uploaded."""

    def on_view(self, panel: "ConsolePanel", event) -> None:
        """The endoscope view or its optics changed."""

    def on_input(self, panel: "ConsolePanel", key: str, event) -> None:
        """A setting changed."""

    def on_button(self, panel: "ConsolePanel", key: str, event) -> None:
        """A button pressed."""

    def on_number(self, panel: "ConsolePanel", key: str, event, values) -> None:
        """A number field submitted."""


#: The message line under the control strip: two lines high, whatever it says (the panel below never moves).
MESSAGE_LINES = 2

#: What the message line says until the page's first drag, by who holds control (each fits two lines).
HINTS = {
    "free": "**New here?** Press *Take control*, then drag an arrow of the **orange ball**: the endoscope tip "
    "follows through the trocar.",
    "holder": "**New here?** Drag an arrow of the **orange ball**: the endoscope tip follows through the trocar. "
    "Drag empty space to turn the camera.",
    "watcher": "**Watching**: someone else moves the arm. Drag empty space to turn your camera; *Take control* "
    "turns on when control is free.",
}

#: The telesurgery link's fields: key, label, default, the values accepted.
LINK_FIELDS = (
    ("m_latency", "Master-to-robot delay [ms]", 0.0, "0-500"),
    ("m_jitter", "Master-to-robot jitter [ms]", 0.0, "0-500"),
    ("m_loss", "Master-to-robot loss [%]", 0.0, "0-99"),
    ("d_latency", "Robot-to-display delay [ms]", 0.0, "0-500"),
    ("d_jitter", "Robot-to-display jitter [ms]", 0.0, "0-500"),
    ("d_loss", "Robot-to-display loss [%]", 0.0, "0-99"),
)


def accepted_range(gain: Gain) -> str:
    """The values a gain's box accepts, as the note under it says them: ``(0, 1e4]`` for a feedback gain."""
    opening = "(" if gain.name in FEEDBACK_GAINS and gain.low <= 0.0 else "["
    return f"{opening}{format_number(gain.low)}, {format_number(gain.high)}]"


class ConsolePanel:
    """The widgets of one page.

    Args:
        app: the app (receives every event of this page).
        client: the page's viser client.
        values: the values in use, by key (see :attr:`inputs`).
        gains: the active law's gains in use, by name [their units].
        token_required: show the token box next to *Take control*.
        task_text: the task's progress line (markdown).
    """

    def __init__(
        self,
        app: PanelCallbacks,
        client: viser.ClientHandle,
        values: dict,
        gains: dict[str, np.ndarray],
        token_required: bool,
        task_text: str = "",
    ) -> None:
        self.app = app
        self.client = client
        self.client_id = client.client_id
        gui = client.gui
        self.gui = gui
        #: value widgets by key; their values mirror the app's values in use
        self.inputs: dict[str, viser.GuiInputHandle] = {}
        self.buttons: dict[str, viser.GuiButtonHandle] = {}
        self.number_fields: dict[str, NumberField] = {}
        self.gain_fields: dict[str, NumberField] = {}
        self._gain_pool: list[NumberField] = []
        self.editable: bool | None = None  # set by the first set_control

        # --- control strip --------------------------------------------------------------
        # one line, whoever holds control: a two-line text moved everything below by a line (19 px)
        self.control_status = gui.add_html(fixed_box("&nbsp;", 1), order=0.0)
        self.token = gui.add_text("Token", "", hint="printed by telemanip serve", order=0.1, visible=token_required)
        self.take = gui.add_button("Take control", color="green", order=0.2)
        self.release = gui.add_button("Release control", visible=False, order=0.3)
        # one line of fixed height for the hint, then the notes and refusals: saying something never moves the panel
        self.message = gui.add_html(fixed_box("&nbsp;", MESSAGE_LINES, wrap=True), order=0.4)
        self._message = ""
        self._hint_pending = True  # the hint shows (when nothing else is said) until the page's first drag
        self._control_role = "free"
        self.take.on_click(lambda event: app.on_take(self, event))
        self.release.on_click(lambda event: app.on_release(self, event))

        # --- settings ---------------------------------------------------------------------
        tabs = gui.add_tab_group(order=3.0)
        with tabs.add_tab("Master"):
            self._input(
                "clutch",
                gui.add_checkbox(
                    "Clutch", values["clutch"], hint="while on, the handle moves freely and the tip holds"
                ),
            )
            self.number_fields["scale"] = NumberField(
                gui,
                "Motion scale [-]",
                values["scale"],
                self._number_commit("scale"),
                default=0.2,
                accepts="0.1-1",
            )
            self._button("to_tip", gui.add_button("Handle to tip", hint="put the handle back on the tip"))
            self._input(
                "tremor",
                gui.add_checkbox(
                    "Tremor filter", values["tremor"], hint="low-pass on the master, against 8-12 Hz tremor"
                ),
            )
            self.number_fields["cutoff"] = NumberField(
                gui,
                "Cutoff [Hz]",  # beside "Tremor filter": one line, where "Tremor cutoff" took two
                values["cutoff"],
                self._number_commit("cutoff"),
                default=2.0,
                accepts="0.05-200",
            )
        with tabs.add_tab("Law"):
            self._input(
                "law",
                gui.add_dropdown(
                    "Law", tuple(CONTROLLERS), initial_value=values["law"], hint="switches live, bumpless"
                ),
            )
            self._button("reset_adaptation", gui.add_button("Reset adaptation", hint="forget the learned parameters"))
            self.gain_folder = gui.add_folder("Gains (Enter applies)")
            with gui.add_folder("What each gain does", expand_by_default=False):
                self.gain_descriptions = gui.add_markdown("")
            self.build_gain_fields(values["law"], gains)
        with tabs.add_tab("Plant"):
            self._input(
                "servo",
                gui.add_dropdown(
                    "Servo loop",
                    SERVO_PROFILES,
                    initial_value=values["servo"],
                    hint="realistic: the controller reads encoder counts, estimates velocity, and its torque "
                    "acts one sample later through a 0.5 ms current loop; ideal: true state, instant torque",
                ),
            )
            self.number_fields["uncertainty"] = NumberField(
                gui,
                "Uncertainty [-]",
                values["uncertainty"],
                self._number_commit("uncertainty"),
                default=0.2,
                accepts="0-0.99",
            )
            self._input(
                "disturbance", gui.add_dropdown("Disturbance", DISTURBANCE_KINDS, initial_value=values["disturbance"])
            )
            self.number_fields["amplitude"] = NumberField(
                gui,
                "Disturbance [x default]",
                values["amplitude"],
                self._number_commit("amplitude"),
                default=1.0,
                accepts="x 5, 5, 2, 0.5, 0.5, 0.2 N m",
            )
            self._input("friction", gui.add_checkbox("Friction", values["friction"]))
            self._input("noise", gui.add_checkbox("Sensor noise", values["noise"]))
            self._button("redraw", gui.add_button("Re-draw the robot", hint="a new random true robot (next seed)"))
        with tabs.add_tab("Run"):
            self._input(
                "scenario",
                gui.add_dropdown(
                    "Scenario", SCENARIOS, initial_value=values["scenario"], hint="path: replay an uploaded CSV"
                ),
            )
            self.upload = gui.add_upload_button(
                "Replay a path CSV...", mime_type=".csv,text/csv", hint="t,x,y,z [s, m], trocar frame"
            )
            self.upload.on_upload(lambda event: app.on_upload(self, event))
            self._button("record", gui.add_button("Start recording the master path", hint="ends in a CSV download"))
            self._button("session_log", gui.add_button(SESSION_LOG_LABEL, hint=SESSION_LOG_HINT))
            self._button("pause", gui.add_button("Pause"))
            self._button("resume", gui.add_button("Resume"))
            self._button("reset", gui.add_button("Reset to home"))
            self._button("fault", gui.add_button("Resume after fault", color="red", visible=False))
        with tabs.add_tab("View"):
            # the camera is each page's own: a watcher may look out of the endoscope too
            self.endoscope = gui.add_checkbox("Endoscope view", False, hint="look out of the endoscope tip")
            self.optics = gui.add_dropdown("Optics", ("0 deg", "30 deg"), initial_value="0 deg")
            self.resolution = gui.add_dropdown(
                "Picture resolution",
                PICTURE_RESOLUTIONS,
                initial_value=PICTURE_RESOLUTIONS[0],
                hint="the scope picture's render scale in this page; auto: full on a GPU, 1/4 where the "
                "browser draws WebGL in software (5-6 frames/s there instead of 1.3)",
            )
            self.endoscope.on_update(lambda event: app.on_view(self, event))
            self.optics.on_update(lambda event: app.on_view(self, event))
            self.resolution.on_update(lambda event: app.on_view(self, event))
            self._input(
                "camera_frame",
                gui.add_checkbox(
                    "Handle moves the picture",
                    values["camera_frame"],
                    hint="camera-frame mapping (on with the endoscope view): the handle's red arrow pans the "
                    "picture right, green tilts it down, blue zooms in; off: the room's axes",
                ),
            )
            self._input(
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
                self._button("roll_left", gui.add_button("Roll -15 deg", hint="turn the scope about its shaft"))
                self._button("roll_right", gui.add_button("Roll +15 deg", hint="turn the scope about its shaft"))
        with tabs.add_tab("Patient"):
            self._input(
                "fixture",
                gui.add_checkbox(
                    "Virtual fixture", values["fixture"], hint="keep the tip target the margin away from tissue"
                ),
            )
            self.number_fields["margin"] = NumberField(
                gui,
                "Fixture margin [mm]",
                values["margin"],
                self._number_commit("margin"),
                default=5.0,
                accepts="0-30",
            )
            # telesurgery: the two directions of the network between surgeon and robot
            with gui.add_folder("Telesurgery link (Enter applies)"):
                for key, label, default, accepts in LINK_FIELDS:
                    self.number_fields[key] = NumberField(
                        gui, label, values[key], self._number_commit(key), default=default, accepts=accepts
                    )
        with tabs.add_tab("Task"):
            self._button(
                "task",
                gui.add_button("Start task", hint="camera navigation: bring each numbered target to the centre"),
            )
            self._input("trainer", gui.add_checkbox(TRAINER_LABEL, values["trainer"], hint=TRAINER_HINT))
            self.task_text = gui.add_markdown(task_text)
            self.follow_text = gui.add_markdown(app.follow.text)

    # --- wiring -----------------------------------------------------------------------------
    def _input(self, key: str, handle: viser.GuiInputHandle) -> None:
        self.inputs[key] = handle
        handle.on_update(lambda event: self.app.on_input(self, key, event))

    def _button(self, key: str, handle: viser.GuiButtonHandle) -> None:
        self.buttons[key] = handle
        handle.on_click(lambda event: self.app.on_button(self, key, event))

    def _number_commit(self, key: str) -> Callable[[viser.GuiEvent, np.ndarray], None]:
        return lambda event, values: self.app.on_number(self, key, event, values)

    def build_gain_fields(self, law: str, gains: dict[str, np.ndarray]) -> None:
        """One field per gain of ``law``, in its physical unit, the default marked.

        The fields are a fixed pool, relabelled on a law switch: widgets made and removed at
        every switch would each leave messages behind in viser's buffers (the server's memory
        grew with every law switch).
        """
        spec = CONTROLLERS[law].gains_spec
        with self.gain_folder:
            while len(self._gain_pool) < len(spec):
                field = NumberField(self.gui, "gain", 0.0, lambda event, values: None, count=6)
                field.set_disabled(not self.editable)
                self._gain_pool.append(field)
        self.gain_fields = {}
        for field, gain in zip(self._gain_pool, spec, strict=False):
            field.configure(
                f"{gain.name} [{gain.unit}]",
                gains[gain.name],
                self._number_commit(f"gain:{gain.name}"),
                default=gain.validate(gain.default),
                accepts=accepted_range(gain),
            )
            self.gain_fields[gain.name] = field
        for field in self._gain_pool[len(spec) :]:
            field.hide()
        # the descriptions, once, folded away: a tooltip on each box covered the boxes above it while one typed
        self.gain_descriptions.content = "One number, or six (joints 1-6).\n\n" + "\n\n".join(
            f"**{gain.name}** [{gain.unit}]: {gain.description}" for gain in spec
        )
        self.reset_adaptation_for(law)

    # --- what the app shows -----------------------------------------------------------------
    def show(self, key: str, value) -> None:
        """Show the value in use for ``key`` (the widget's callbacks see no client: not a user action)."""
        if key in self.inputs:
            self.inputs[key].value = value
        elif key in self.number_fields:
            self.number_fields[key].show(value)
        elif key.startswith("gain:") and key[5:] in self.gain_fields:
            self.gain_fields[key[5:]].show(value)

    def expire_refusals(self) -> None:
        """Give each number field its own note back once its refusal has been shown long enough."""
        for field in (*self.number_fields.values(), *self.gain_fields.values()):
            field.expire_refusal()

    def commit_pending(self, event: viser.GuiEvent) -> None:
        """The page went on to another control: commit any number it was typing (the blur rule)."""
        for field in (*self.number_fields.values(), *self.gain_fields.values()):
            field.commit_pending(event)

    def say(self, text: str) -> None:
        """Put ``text`` (markdown's bold and italic) on the message line; "" clears it (back to the hint, if due)."""
        self._show_message(text or (HINTS[self._control_role] if self._hint_pending else ""))

    @property
    def message_text(self) -> str:
        """What the message line says (markdown)."""
        return self._message

    def found_the_handle(self) -> None:
        """The page dragged (the handle or the picture): the hint has done its job, and so has any note."""
        self._hint_pending = False
        self._show_message("")

    def _show_message(self, text: str) -> None:
        if text == self._message:
            return
        self._message = text
        self.message.content = fixed_box(inline_markdown(text) if text else "&nbsp;", MESSAGE_LINES, wrap=True)

    def reset_adaptation_for(self, law: str) -> None:
        """*Reset adaptation* only for a law that adapts (and only for the holder, as every control)."""
        button = self.buttons["reset_adaptation"]
        button.disabled = not (self.editable and CONTROLLERS[law].adapts)
        button.label = "Reset adaptation" if CONTROLLERS[law].adapts else "Reset adaptation (this law does not adapt)"
        self._law = law

    def set_control(self, holder: int | str | None, engine_note: str | None) -> None:
        """Who holds control, as this page sees it; the panel is editable only for the holder.

        Args:
            holder: the page (client id) that holds control, a program's name (``API client ...``), or None.
            engine_note: why nobody can hold control now (the engine restarts), or None.
        """
        mine = holder == self.client_id
        if engine_note:
            text = f"**{engine_note}**"
        elif holder is None:
            text = "**Control is free.** Take it to move the arm."
        elif mine:
            text = "**You hold control**: only you move the arm."
        elif isinstance(holder, str):
            text = f"{holder} holds control; **you are watching**."
        else:  # named as the engine names it to programs refused control
            text = f"Page client {holder} holds control; **you are watching**."
        self.control_status.content = fixed_box(inline_markdown(text), 1)
        # a watcher's Take control stays, greyed: the same strip for every role, so nothing below it moves
        self.take.visible = not mine
        self.take.disabled = holder is not None or bool(engine_note)
        self.release.visible = mine
        self.set_editable(mine)
        role = "holder" if mine else "free" if holder is None else "watcher"
        if self._hint_pending and self._message in ("", HINTS[self._control_role]):
            self._show_message(HINTS[role])  # the hint for this page's new role (a note stays)
        self._control_role = role

    def set_editable(self, editable: bool) -> None:
        """Enable every setting for the holder; disable them for a watcher."""
        if editable == self.editable:
            return
        self.editable = editable
        for handle in (*self.inputs.values(), *self.buttons.values(), self.upload):
            handle.disabled = not editable
        for field in (*self.number_fields.values(), *self._gain_pool):
            field.set_disabled(not editable)
        self.reset_adaptation_for(self._law)
