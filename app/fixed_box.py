"""A box of fixed height for the panel: what it shows changes, the panel below it does not move.

The status, the events and each page's message line are such boxes. Their height is set in
lines of text; a line either stays one line (``wrap=False``: cut with an ellipsis, for the
status, whose lines are written to fit) or wraps (the message line, the events: a refusal's
reason must be readable), and what does not fit is clipped or, with ``scroll=True``,
scrolled inside the box.
"""

import html
import re

#: Line height [em] and the font sizes of the boxes (proportional text, monospace).
LINE_HEIGHT_EM = 1.35
TEXT_SIZE, MONOSPACE_SIZE = "0.82em", "0.72em"


def fixed_box(inner: str, lines: int, monospace: bool = False, wrap: bool = False, scroll: bool = False) -> str:
    """HTML for ``inner`` (HTML) in a box ``lines`` lines high.

    Args:
        inner: the box's content, HTML.
        lines: its height in lines of text.
        monospace: a monospace font (the events), else the panel's proportional one.
        wrap: long lines wrap; else each stays one line, cut with an ellipsis.
        scroll: what does not fit scrolls inside the box; else it is clipped.
    """
    font = f"font-family:monospace;font-size:{MONOSPACE_SIZE};" if monospace else f"font-size:{TEXT_SIZE};"
    flow = "white-space:normal;overflow-wrap:anywhere;" if wrap else "white-space:nowrap;text-overflow:ellipsis;"
    overflow = "overflow-y:auto;overflow-x:hidden;" if scroll else "overflow:hidden;"
    return (
        f"<div style='height:{LINE_HEIGHT_EM * lines:.2f}em;{overflow}line-height:{LINE_HEIGHT_EM}em;{flow}"
        f"{font}padding:0 0.5em'>{inner}</div>"
    )


def inline_markdown(text: str) -> str:
    """The panel's notes, written in markdown's ``**bold**`` and ``_italic_``/``*italic*``, as HTML.

    Only these two marks: a note is one or two lines. An underscore inside a word (``K_D``)
    is text, not a mark. Everything else is escaped.
    """
    escaped = html.escape(text, quote=False)
    escaped = re.sub(r"\*\*(.+?)\*\*", r"<b>\1</b>", escaped)
    return re.sub(r"(?<![\w*])[*_](?![\s*_])(.+?)(?<![\s*_])[*_](?![\w*])", r"<i>\1</i>", escaped)
