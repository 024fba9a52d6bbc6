"""Which pages draw the master handle's arrows: the control holder's, and only in the room view.

Why: the arrows (viser's transform controls) are something to drag. On a watcher's page
they were a false promise: its drag was refused and the server sent the handle's position
back, yet a user saw the watcher's arrows stay about 50 px off the ball for over a minute
(our own real-mouse drags as a watcher saw them return; the page's gizmo moves itself while
dragged, and the server's snap-back races the drag's own messages). A page that may not
move the arm now shows the orange ball and its label, but no arrows to drag.

How: viser 1.1.1's client-scoped scene nodes shadow the server's namesakes for that page
only; a hidden client-scoped ``/master_handle`` (and ``/instrument_handles``) hides the arrows
there. One object decides, for every page, from both reasons to hide them (not in control, looking through the scope),
so the two never remove each other's node.
"""

import viser

from telemanip_app.instrument_view import HANDLES_NODE as INSTRUMENT_HANDLES_NODE

#: The scene nodes of the handles' arrows: the scope's (:class:`telemanip_app.scene.ArmScene`) and the
#: instruments' (:mod:`telemanip_app.instrument_view`).
HANDLE_NODES = ("/master_handle", INSTRUMENT_HANDLES_NODE)


class HandleArrows:
    """Shows the handle's arrows in the pages that may drag them, hides them in the others."""

    def __init__(self) -> None:
        self._hidden: dict[int, list[viser.SceneNodeHandle]] = {}

    def update(self, client: viser.ClientHandle, draggable: bool) -> None:
        """Show (``draggable``) or hide the arrows in ``client``'s page."""
        nodes = self._hidden.get(client.client_id)
        if draggable and nodes is not None:
            for node in nodes:
                node.remove()
            del self._hidden[client.client_id]
        elif not draggable and nodes is None:
            self._hidden[client.client_id] = [
                client.scene.add_frame(name, show_axes=False, visible=False) for name in HANDLE_NODES
            ]

    def shown(self, client_id: int) -> bool:
        """The arrows are drawn in this page."""
        return client_id not in self._hidden

    def forget(self, client_id: int) -> None:
        """The page left (its client-scoped nodes went with it)."""
        self._hidden.pop(client_id, None)
