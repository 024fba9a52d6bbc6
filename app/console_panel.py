"""One page's panel: its own widgets, editable for the control holder and read-only for a watcher.

viser's shared GUI shows the same widget, enabled or not, to every page. Each page gets
its own copy of the settings panel instead, so a watcher's copy can be disabled while the
holder's is live. The app keeps the values in use and shows them in every copy; the
panel only forwards what its page does (:class:`telemanip_app.telemanip_app.TelemanipApp` decides).

Layout, top to bottom, for a 1280 x 800 window: the control strip (who holds control,
*Take control*), the shared status and the chart tabs (see :mod:`telemanip_app.live_plots`), a note
line for refusals, then the settings in tabs, each built by its own module
(:mod:`telemanip_app.tabs`): Master, Law, Plant, Run, View (endoscope view, optics, camera-frame
mapping, scope roll), Patient (virtual fixture, telesurgery latency) and Task (the camera-navigation task).
"""

from collections.abc import Callable
from typing import Protocol

import numpy as np
import viser

from telemanip_app.fixed_box import fixed_box, inline_markdown
from telemanip_app.number_field import NumberField
from telemanip_app.tabs import TABS, law_tab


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

    @property
    def task(self):
        """The camera-navigation task's panel (the Task tab shows its score line: ``task.text``)."""

    @property
    def follow(self):
        """The camera's live measures (the Task tab shows ``follow.text``)."""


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

#: What the picture does for this page, said when it starts looking through the scope: by role (a watcher
#: cannot steer, so it is not told to click), and for the holder in trainer mode (a click does not aim).
SCOPE_HINTS = {
    "holder": "**In the picture**: click a point to centre it; drag to pan, shift-drag to zoom, ctrl-drag around "
    "the centre to roll, alt-drag a tool's tip to move it.",
    "trainer": "**In the picture** (trainer mode: a click does not aim): drag to pan, shift-drag to zoom, "
    "ctrl-drag around the centre to roll, alt-drag a tool's tip to move it.",
    "free": "**Looking through the scope.** Press *Take control* to steer it from the picture.",
    "watcher": "**Watching through the scope**: someone else steers it.",
}


class ConsolePanel:
    """The widgets of one page.

    Args:
        app: the app (receives every event of this page).
        client: the page's viser client.
        values: the values in use, by key (see :attr:`inputs`).
        gains: the active law's gains in use, by name [their units].
        token_required: show the token box next to *Take control*.
    """

    def __init__(
        self,
        app: PanelCallbacks,
        client: viser.ClientHandle,
        values: dict,
        gains: dict[str, np.ndarray],
        token_required: bool,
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
        self.gain_pool: list[NumberField] = []  # the Law tab's fields, relabelled on a law switch
        self.law = str(values["law"])  # whose gains the fields show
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
        self._in_scope = False  # the page looks through the scope (its hint is the picture's)
        self._trainer = False
        self.take.on_click(lambda event: app.on_take(self, event))
        self.release.on_click(lambda event: app.on_release(self, event))

        # --- settings, one tab a module (telemanip_app.tabs) ------------------------------------
        tabs = gui.add_tab_group(order=3.0)
        for tab in TABS:
            with tabs.add_tab(tab.TITLE):
                tab.build(self, values)
        self.build_gain_fields(values["law"], gains)

    # --- wiring: what a tab's ``build`` registers its widgets with --------------------------
    def input(self, key: str, handle: viser.GuiInputHandle) -> None:
        """A value widget for ``key``: its changes go to the app's ``on_input``."""
        self.inputs[key] = handle
        handle.on_update(lambda event: self.app.on_input(self, key, event))

    def button(self, key: str, handle: viser.GuiButtonHandle) -> None:
        """A button for ``key``: its presses go to the app's ``on_button``."""
        self.buttons[key] = handle
        handle.on_click(lambda event: self.app.on_button(self, key, event))

    def number(self, key: str, label: str, value: float, default: float, accepts: str) -> NumberField:
        """A number box for ``key`` (Enter commits it to the app's ``on_number``), its default and range noted."""
        field = NumberField(self.gui, label, value, self.number_commit(key), default=default, accepts=accepts)
        self.number_fields[key] = field
        return field

    def number_commit(self, key: str) -> Callable[[viser.GuiEvent, np.ndarray], None]:
        """What a number box of ``key`` calls when its value is committed."""
        return lambda event, values: self.app.on_number(self, key, event, values)

    def build_gain_fields(self, law: str, gains: dict[str, np.ndarray]) -> None:
        """The Law tab's fields become ``law``'s gains (:func:`telemanip_app.tabs.law_tab.build_gain_fields`)."""
        law_tab.build_gain_fields(self, law, gains)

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

    def _view_hint(self, role: str | None = None) -> str:
        """The hint for this page's view and ``role`` (its own role if None)."""
        role = role or self._control_role
        if not self._in_scope:
            return HINTS[role]
        return SCOPE_HINTS["trainer" if role == "holder" and self._trainer else role]

    def set_view(self, in_scope: bool, trainer: bool = False) -> None:
        """The page looks through the scope (``trainer``: trainer mode) or at the room: its hint follows.

        Entering the scope always says what the picture does; leaving it takes that hint away (the room's
        comes back while the page has not dragged yet), and a note said meanwhile stays.
        """
        before = self._view_hint()
        self._in_scope, self._trainer = bool(in_scope), bool(trainer)
        if in_scope:
            self._show_message(self._view_hint())
        elif self._message == before:
            self._show_message(HINTS[self._control_role] if self._hint_pending else "")

    def found_the_handle(self) -> None:
        """The page dragged (the handle or the picture): the hint has done its job, and so has any note."""
        self._hint_pending = False
        self._show_message("")

    def _show_message(self, text: str) -> None:
        if text == self._message:
            return
        self._message = text
        self.message.content = fixed_box(inline_markdown(text) if text else "&nbsp;", MESSAGE_LINES, wrap=True)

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
        if self._message == self._view_hint() and self._message:
            self._show_message(self._view_hint(role))  # the hint for this page's new role (a note stays)
        elif self._hint_pending and self._message in ("", HINTS[self._control_role]):
            self._show_message(self._view_hint(role))
        self._control_role = role

    def set_editable(self, editable: bool) -> None:
        """Enable every setting for the holder; disable them for a watcher."""
        if editable == self.editable:
            return
        self.editable = editable
        for handle in (*self.inputs.values(), *self.buttons.values(), self.upload):
            handle.disabled = not editable
        for field in (*self.number_fields.values(), *self.gain_pool):
            field.set_disabled(not editable)
        law_tab.show_reset_adaptation(self, self.law)
