"""The settings' tabs of a page's panel, one module a tab, in the order the panel shows them.

Each tab module has:

* ``TITLE``: the tab's name on the page;
* ``WHAT``: for each of its keys, what a refused request tried to do (``"switch the law"``);
* ``build(panel, values)``: its widgets in a page's :class:`~telemanip_app.console_panel.ConsolePanel`
  (``values``: the values in use), registered with ``panel.input``, ``panel.button`` and ``panel.number``;
* ``apply(app, key, value)``: a value one of its widgets asked for, applied to the session (the app
  has checked that the page holds control, and records the value in use afterwards);
* ``press(app, key, panel)``: one of its buttons pressed in ``panel``'s page.

A new setting goes into the tab where a user looks for it: its widget in ``build``, what it does in
``apply`` or ``press``, its refusal's words in ``WHAT``, and its initial value in the app's values.
"""

from telemanip_app.tabs import law_tab, master_tab, patient_tab, plant_tab, run_tab, task_tab, view_tab

#: The tabs, left to right.
TABS = (master_tab, law_tab, plant_tab, run_tab, view_tab, patient_tab, task_tab)

#: The tab that owns each key.
TAB_OF = {key: tab for tab in TABS for key in tab.WHAT}

#: What a refused request tried to do, by key (every tab's).
WHAT = {key: what for tab in TABS for key, what in tab.WHAT.items()}

__all__ = ["TABS", "TAB_OF", "WHAT"]
