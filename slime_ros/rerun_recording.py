"""A rerun `.rrd` of a run, written headless (rerun-sdk 0.41).

Entities: `slime/points` (Points3D coloured by speed), `keyframe/points`
and `keyframe/mesh` (Mesh3D) when a keyframe starts, `metrics/<name>`
scalars (RMS to the keyframe, kinetic energy). Timelines: `step` (sequence)
and `sim_time` (duration, seconds). Colours use a fixed speed scale, so a
colour means the same speed at every step."""
import os

import numpy as np
import rerun as rr

from solver.keyframes.mesh_files import load_mesh
from solver.rotation import rotation_matrix

STILL, FAST = np.array([40, 90, 220], np.float32), np.array([230, 40, 30], np.float32)


def speed_colors(speed, top):
    """RGB uint8 per particle, blue at rest to red at `top` m/s and above."""
    s = np.clip(np.nan_to_num(np.asarray(speed, np.float32)) / top, 0.0, 1.0)[:, None]
    return ((1.0 - s) * STILL + s * FAST).astype(np.uint8)


def file_outline(path, scale, volume=None):
    """The outline of a mesh file (for a log converted later, when only the path is known): scaled (to
    `volume` if given and the mesh is watertight), about its centre of mass (else its vertices' mean)."""
    mesh = load_mesh(path, 2_000_000)
    if volume is not None and mesh.is_watertight and mesh.volume > 0:
        scale = (volume / mesh.volume) ** (1.0 / 3.0)
    vertices = np.asarray(mesh.vertices, np.float64) * scale
    middle = mesh.center_mass * scale if mesh.is_watertight else vertices.mean(axis=0)
    return (vertices - middle).astype(np.float32), np.asarray(mesh.faces, np.uint32)


def posed_mesh(outline, orientation, centre):
    """(vertices, faces) of a keyframe's outline (the scaled mesh about its
    particles' centroid) turned by `orientation` and moved to `centre`."""
    vertices, faces = outline
    posed = np.asarray(vertices, np.float64) @ rotation_matrix(orientation).T + np.asarray(centre, np.float64)
    return posed.astype(np.float32), faces


class RerunRecorder:
    def __init__(self, path, speed_scale=1.0, app_id='slime_ros'):
        if speed_scale <= 0:
            raise ValueError(f'speed_scale must be positive, got {speed_scale}')
        self.path = path
        self.speed_scale = speed_scale
        os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
        self._rec = rr.RecordingStream(app_id)
        self._rec.save(path)
        self.finished = False

    def _at(self, step, t):
        self._rec.set_time('step', sequence=int(step))
        self._rec.set_time('sim_time', duration=float(t))

    def points(self, step, t, positions, speed, radius):
        self._at(step, t)
        self._rec.log('slime/points', rr.Points3D(np.asarray(positions, np.float32), radii=radius,
                                                  colors=speed_colors(speed, self.speed_scale)))

    def scalars(self, step, t, **values):
        self._at(step, t)
        for name, value in values.items():
            self._rec.log(f'metrics/{name}', rr.Scalars(float(value)))

    def keyframe(self, step, t, positions, radius, mesh=None):
        """The keyframe's particles, and its (vertices, faces) mesh if given."""
        self._at(step, t)
        self._rec.log('keyframe/points', rr.Points3D(np.asarray(positions, np.float32), radii=radius,
                                                     colors=[120, 200, 120]))
        if mesh is not None:
            vertices, faces = mesh
            self._rec.log('keyframe/mesh', rr.Mesh3D(vertex_positions=vertices, triangle_indices=faces,
                                                     albedo_factor=[120, 200, 120, 90]))

    def finish(self):
        if self.finished:
            return
        self.finished = True
        self._rec.flush()
        self._rec.disconnect()
