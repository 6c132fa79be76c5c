"""What a run shows besides particles: the surface and the depth camera's image, each at its own rate of
simulated time, attached to the frames they are due on (frame.reports 'surface', 'camera').

Built only for a scene with a `surface` or `camera` block (or a run that asks for a surface rate): a scene
with neither imports and computes none of it."""
import time
from dataclasses import dataclass

import numpy as np

from ..due import Due
from ..schema import SceneError, check_section
from .settings import SURFACE, load_camera, scene_surface_rate


@dataclass(frozen=True)
class DepthImage:
    """One camera image: depth (H, W) float32 metres (NaN: nothing hit), the camera's pose (world <- optical)
    and its intrinsics; `points` (M, 3) in the optical frame when the camera publishes them."""
    depth: np.ndarray
    position: np.ndarray
    orientation: np.ndarray
    intrinsics: object
    frame_id: str
    points: np.ndarray = None


def checked_camera(params, source):
    """(intrinsics, position, orientation) of a camera block (settings.CAMERA); SceneError naming `source` (the
    scene or camera file) and the problem. What a batch spec checks before any job runs."""
    from . import camera
    try:
        intrinsics = camera.check_intrinsics(
            params.width, params.height, params.fx, params.fy,
            (params.width - 1) / 2 if params.cx is None else params.cx,
            (params.height - 1) / 2 if params.cy is None else params.cy, params.near, params.far)
        if (params.look_at is None) == (params.orientation is None):
            raise camera.CameraError('give the camera either look_at (a point) or orientation (a quaternion)')
        q = params.orientation if params.look_at is None else camera.look_at(params.position, params.look_at,
                                                                              params.up)
        return (intrinsics, *camera.check_pose(params.position, q))
    except camera.CameraError as exc:
        raise SceneError(f'{source}: camera: {exc}') from None


class Camera:
    """A camera block, checked: its pose (movable by command_pose), intrinsics, noise and rate."""

    def __init__(self, params, source):
        from . import camera
        self._camera = camera
        self.intrinsics, self.position, self.orientation = checked_camera(params, source)
        self.noise = camera.Noise(**params.noise)
        self.rng = np.random.default_rng(params.noise.seed)
        self.points, self.frame_id = params.points, params.frame_id
        self.depth = np.empty((params.height, params.width), np.float32)

    def command_pose(self, position, orientation):
        """Move the camera (from the next image on); CameraError, nothing changed, if the pose is not usable."""
        self.position, self.orientation = self._camera.check_pose(position, orientation)

    def image(self, surface):
        depth = self._camera.render_depth(surface.vertices, surface.faces, self.position, self.orientation,
                                          self.intrinsics, self.depth)
        self._camera.add_noise(depth, self.noise, self.rng)
        depth = depth.copy()  # the frame keeps it; the buffer is drawn into again
        points = self._camera.points_in_camera(depth, self.intrinsics) if self.points else None
        return DepthImage(depth, self.position.copy(), self.orientation.copy(), self.intrinsics, self.frame_id,
                          points)


class Views:
    """The scene's surface and camera for one model. `surface_rate`: reconstructions per simulated second
    published with the frames (0: only when the camera needs one); `seconds`: wall time spent, by part."""

    def __init__(self, scene, model, surface_rate=None, camera_file=None, with_camera=True):
        """`camera_file`: a camera file (settings.load_camera) in place of the scene's camera block; with_camera
        False: no camera at all (a run that records no images)."""
        from .reconstruct import Reconstructor
        settings = scene.surface if scene.surface is not None else check_section({}, SURFACE, scene.source,
                                                                                 'surface')
        self.reconstruct = Reconstructor(settings, model.spacing, scene.density)
        if surface_rate is None:  # the scene's own, or none (a camera's surface only)
            surface_rate = scene_surface_rate(scene, 0.0)
        self.surface_due = Due(surface_rate)
        camera = (load_camera(camera_file) if camera_file else scene.camera) if with_camera else None
        self.camera = Camera(camera, camera_file or scene.source) if camera is not None else None
        self.camera_due = Due(camera.rate if camera is not None else 0.0)
        self.seconds = {'surface': 0.0, 'camera': 0.0}
        self.made = {'surface': 0, 'camera': 0}

    @property
    def surface_rate(self):
        return self.surface_due.rate

    @surface_rate.setter
    def surface_rate(self, rate):
        self.surface_due.rate = rate

    def summary(self):
        """How many surfaces and images the run made and their mean cost, ms (for summaries)."""
        out = {'surfaces': self.made['surface'], 'ms_per_surface': _mean_ms(self.seconds['surface'], self.made['surface'])}
        if self.camera is not None:
            out.update(images=self.made['camera'], ms_per_image=_mean_ms(self.seconds['camera'], self.made['camera']))
        return out

    def add(self, frame):
        """Attach the views due on this frame to frame.reports; returns the frame."""
        publish, look = self.surface_due(frame.time), self.camera is not None and self.camera_due(frame.time)
        if not (publish or look):
            return frame
        began = time.perf_counter()
        surface = self.reconstruct(frame.positions, frame.velocities)
        surfaced = time.perf_counter()
        self.seconds['surface'] += surfaced - began
        self.made['surface'] += 1
        if publish:
            frame.reports['surface'] = surface
        if look:
            frame.reports['camera'] = self.camera.image(surface)
            self.seconds['camera'] += time.perf_counter() - surfaced
            self.made['camera'] += 1
        return frame


def _mean_ms(seconds, count):
    return 1e3 * seconds / count if count else None
