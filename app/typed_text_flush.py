"""What a person types reaches the server before the Enter (or the click) that commits it.

Why: viser 1.1.1's page sends every GUI message through one 50 ms throttle that keeps only
the *latest* message. Typing ``40`` and pressing Enter within 50 ms (a person typing at
speed does) sent ``4`` at once, held back ``40``, then replaced it with the form's submit:
the server committed ``4`` while the box showed ``40``. The same loss hits a click on
another control within 50 ms of the last keystroke (the click replaces the held value).

How: :data:`FLUSH_SCRIPT`, run once in each page on connect, listens (capture phase, before
the page's own handlers) for Enter in a text box and for a text box losing focus, and sends
the box's text to the server at once through the page's own unthrottled sender
(``window.__viserMutable.sendMessage``, which the throttle itself calls), keyed by the
input's id (its ``<label for=...>``). The throttled copy that may follow carries the same
text, which the server ignores as unchanged. Only editable single-line text boxes are
flushed (not dropdowns, not number spinners). Where the page lacks that sender (another
viser release), nothing is flushed, and :class:`telemanip_app.number_field.NumberField` still
echoes what it committed, so the box shows what runs; the browser test fails there.
"""

import viser

from telemanip_app.page_script import run_in_page

FLUSH_SCRIPT = """(() => {
  if (window.__telemanipTypedTextFlush) return;
  window.__telemanipTypedTextFlush = true;
  const uuidOf = (input) => {
    // viser's labelled input: <label for=UUID> and the input share the nearest ancestor that holds both
    for (let node = input.parentElement; node; node = node.parentElement) {
      const label = node.querySelector("label[for]");
      if (label) return label.getAttribute("for");
    }
    return null;
  };
  const flush = (event) => {
    const input = event.target;
    if (!(input instanceof HTMLInputElement) || input.type !== "text" || input.readOnly || input.disabled) return;
    if (input.inputMode === "decimal" || input.inputMode === "numeric") return;
    if (event.type === "keydown" && (event.key !== "Enter" || event.isComposing)) return;
    const mutable = window.__viserMutable;
    const uuid = uuidOf(input);
    if (!uuid || !mutable || typeof mutable.sendMessage !== "function") return;
    mutable.sendMessage({ type: "GuiUpdateMessage", uuid, updates: { value: input.value } });
  };
  document.addEventListener("keydown", flush, true);
  document.addEventListener("focusout", flush, true);
})();"""


def install_typed_text_flush(client: viser.ClientHandle) -> None:
    """Make ``client``'s page send a text box's text before the Enter or the click that commits it."""
    run_in_page(client, FLUSH_SCRIPT)
