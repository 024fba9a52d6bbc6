"""The inside of the patient in the viser scene: anatomy, the scope's own light, task targets, the endoscope camera.

* The tissues of :class:`telemanip.engine.Patient` are added once, in the trocar's frame,
  with their per-vertex tissue colours (``add_mesh_trimesh`` keeps them). The cavity wall
  faces inwards, so from the room the organs show through the translucent patient and
  from the scope the wall closes the view.
* The scope carries a spot light at its tip, pointing along the view, with quadratic
  decay: the picture is bright in the centre and falls off with distance, as in
  laparoscopy. It moves with the tip every frame (:meth:`AnatomyView.follow_scope`).
* The task's numbered targets are small spheres: yellow pending, cyan the current one, grey
  done. Their numbers stand in a row of callouts under them (:mod:`telemanip_app.target_labels`:
  at each target, as they were, they overlapped at the default room camera).
* :meth:`AnatomyView.look_through_scope` puts a client's camera at the tip with the
  scope's optics (0 or 30 deg), its field of view and 4-250 mm clipping;
  :meth:`AnatomyView.leave_scope` gives the client its room camera back. Each client has
  its own camera, so one browser tab can show the room and another the scope.

Hook-up (for the lead, after the console layout lands): build one ``AnatomyView`` after
the ``ArmScene``; in the display loop call ``follow_scope(tip_pose, optics)`` and, for every
client in endoscope view, ``look_through_scope(client, tip_pose, optics)``; call
``leave_scope(client)`` when its *Endoscope view* box is cleared.
"""

import threading

import numpy as np
import viser

from telemanip.engine import Patient
from telemanip.model import EndoscopeCamera, Trocar, quaternion_wxyz
from telemanip_app.target_labels import TargetLabels

#: Target sphere colours: pending, current, done (RGB 0-255).
TARGET_PENDING, TARGET_CURRENT, TARGET_DONE = (250, 210, 40), (40, 200, 255), (150, 150, 150)

#: The scope light: a white LED source, its cone half-angle [rad] (wider than the 70 deg view) and
#: intensity (three.js physical units at decay 2, chosen so tissue at 50 mm is well exposed with the
#: scope view's room lights off, telemanip_app.scope_overlay; 0.004 was right with them on).
SCOPE_LIGHT_ANGLE = np.radians(60.0)
SCOPE_LIGHT_INTENSITY = 0.012


class AnatomyView:
    """Anatomy meshes, scope light, targets and endoscope cameras in a viser scene.

    Args:
        server: the viser server.
        patient: anatomy and task targets (trocar frame).
        trocar: the trocar (places the patient's frame in the room).
        field_of_view_deg: the scope's vertical field of view [deg].
    """

    def __init__(self, server: viser.ViserServer, patient: Patient, trocar: Trocar, field_of_view_deg: float = 70.0):
        self.server = server
        self.patient = patient
        self.trocar = trocar
        self.field_of_view_deg = float(field_of_view_deg)
        scene = server.scene
        scene.add_frame(
            "/patient", show_axes=False, position=tuple(trocar.origin), wxyz=tuple(quaternion_wxyz(trocar.pose[:3, :3]))
        )
        self.tissues = [
            scene.add_mesh_trimesh(f"/patient/{t.name}", t.mesh, cast_shadow=False, receive_shadow=False)
            for t in patient.anatomy.tissues
        ]
        self.light = scene.add_light_spot(
            "/scope_light",
            color=(255, 250, 240),
            intensity=SCOPE_LIGHT_INTENSITY,
            angle=float(SCOPE_LIGHT_ANGLE),
            penumbra=0.6,
            decay=2.0,
            distance=0.0,
            direction=(0.0, 0.0, 1.0),  # along the camera's view (OpenCV +z)
        )
        self.target_spheres = []
        for target in patient.targets:
            sphere = scene.add_icosphere(
                f"/patient/targets/{target.number}", radius=0.003, color=TARGET_PENDING, position=tuple(target.position)
            )
            self.target_spheres.append(sphere)
        world = np.array([trocar.pose[:3, :3] @ t.position + trocar.pose[:3, 3] for t in patient.targets])
        self.target_labels = TargetLabels(scene, world, [t.number for t in patient.targets], trocar.origin)
        self._room_cameras: dict[int, tuple] = {}
        self._shown_progress = -1
        self._progress_lock = threading.Lock()

    def camera_pose(self, tip_pose: np.ndarray, optics_deg: float) -> np.ndarray:
        """4x4 world pose of the endoscope camera for a 4x4 world tip pose."""
        return EndoscopeCamera(optics_deg, self.field_of_view_deg).pose(tip_pose)

    def follow_scope(self, tip_pose: np.ndarray, optics_deg: float = 0.0) -> None:
        """Move the scope light to the tip, pointing along the view."""
        pose = self.camera_pose(tip_pose, optics_deg)
        self.light.position = tuple(pose[:3, 3])
        self.light.wxyz = tuple(quaternion_wxyz(pose[:3, :3]))

    def look_through_scope(self, client: viser.ClientHandle, tip_pose: np.ndarray, optics_deg: float = 0.0) -> None:
        """Put ``client``'s camera at the tip with the scope's optics, field of view and clipping."""
        camera = client.camera
        if client.client_id not in self._room_cameras:
            self._room_cameras[client.client_id] = (
                camera.fov,
                camera.near,
                camera.far,
                tuple(camera.position),
                tuple(camera.look_at),
                tuple(camera.up_direction),
            )
            optics = EndoscopeCamera(optics_deg, self.field_of_view_deg)
            camera.fov = np.radians(optics.field_of_view_deg)
            camera.near = optics.near
            camera.far = optics.far
        pose = self.camera_pose(tip_pose, optics_deg)
        camera.wxyz = quaternion_wxyz(pose[:3, :3])
        camera.position = pose[:3, 3]

    def leave_scope(self, client: viser.ClientHandle) -> None:
        """Give ``client`` its room camera back: field of view, clipping, place, aim and up direction."""
        saved = self._room_cameras.pop(client.client_id, None)
        if saved is not None:
            camera = client.camera
            camera.fov, camera.near, camera.far = saved[:3]
            camera.up_direction = saved[5]
            camera.position, camera.look_at = saved[3], saved[4]

    def forget(self, client_id: int) -> None:
        """A client left."""
        self._room_cameras.pop(client_id, None)

    def show_progress(self, completed: int) -> None:
        """Colour the targets: done, current, pending (``completed`` targets done)."""
        # the task's start (a page's callback) and its scoring (the display loop) both call this:
        # one at a time, and the progress counts as shown only once every colour was sent, so a
        # call that failed half-way is redone by the next
        with self._progress_lock:
            if completed == self._shown_progress:
                return
            for index, sphere in enumerate(self.target_spheres):
                sphere.color = (
                    TARGET_DONE if index < completed else TARGET_CURRENT if index == completed else TARGET_PENDING
                )
            self._shown_progress = completed
