"""A rerun `.rrd` of a run, written headless (rerun-sdk 0.46), with the layout it opens in.

Entities: `slime/points` (Points3D coloured by speed; with several materials `slime/materials`, the same
points by material, left out of the layout's 3D view: add it there or to a view of its own), `keyframe/points`
and `keyframe/mesh` (Mesh3D) when a keyframe starts (cleared when it is
released), `metrics/<name>` scalars (RMS to the keyframe, kinetic energy), `slime/surface` (Mesh3D by
speed) and `camera` (its pose and pinhole, `camera/depth` its DepthImage, metres) when the run has them, and
with colliders
`colliders/<name>/<part>` (a part's shape, as ~/colliders draws it, logged once and moved by a Transform3D
each step) and `wrench/<name>/force` and `/torque` (three series each: x, y, z).
Timelines: `step` (sequence) and `sim_time` (duration, seconds). Colours use
a fixed speed scale, so a colour means the same speed at every step. The
file carries a blueprint (`layout`): the viewer opens on a 3D view of the
slime and the keyframe, the two plots beside it and the step timeline."""
import os

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from slime_ros.topics.speed_colours import speed_colors
from solver.keyframes.mesh_files import load_mesh
from solver.rotation import rotation_matrix

PLOTS = {'rms': 'RMS to the keyframe, m', 'kinetic_energy': 'kinetic energy, J'}
MATERIAL_COLORS = [(150, 150, 160), (230, 120, 60), (70, 150, 230), (120, 200, 90), (200, 90, 200), (240, 200, 60)]


def layout(colliders=(), views=()):
    """The viewer's layout: the 3D view (slime, keyframe, colliders, camera) with the plots stacked beside it
    (each collider's force, the depth image), and the time panel open on the `step` timeline. With a surface
    the 3D view shows it and hides the particles (one click on slime/points in the view's entities shows
    them); the points by material (slime/materials) are left out of it, to be added to it or to a view of
    their own in the viewer."""
    hidden = {'slime/points': rrb.EntityBehavior(visible=False)} if 'surface' in views else None
    scene = rrb.Spatial3DView(origin='/', contents=['+ /slime/**', '- /slime/materials', '+ /keyframe/**',
                                                    '+ /colliders/**', '+ /camera/**',
                                                    '- /camera/depth'],  # the frustum, not the depth's points
                              name='slime', overrides=hidden)
    views = ([rrb.Spatial2DView(origin='/camera', name='depth camera')] if 'camera_depth' in views else []) + \
        [rrb.TimeSeriesView(origin=f'/metrics/{name}', name=title) for name, title in PLOTS.items()]
    views += [rrb.TimeSeriesView(origin=f'/wrench/{name}/force', name=f'{name}: force on it, N') for name in colliders]
    plots = rrb.Vertical(*views)
    return rrb.Blueprint(rrb.Horizontal(scene, plots, column_shares=[3, 2]),
                         rrb.TimePanel(timeline='step', state='expanded'), collapse_panels=True)


def file_mesh(path):
    """(vertices, faces) of a mesh file as stored (for a log converted later, posed by its target marker)."""
    mesh = load_mesh(path, 2_000_000)
    return np.asarray(mesh.vertices, np.float64), np.asarray(mesh.faces, np.uint32)


def _keyframe_path(body):
    return 'keyframe' if body is None else f'keyframe/body_{body}'


def posed_mesh(outline, orientation, centre, scale=1.0):
    """(vertices, faces) of a mesh scaled by `scale`, turned by `orientation` and moved by `centre`: a
    keyframe's outline (the scaled mesh about its particles' centroid) onto the centroid, or a file as stored
    by its target marker's scale and pose."""
    vertices, faces = outline
    posed = scale * np.asarray(vertices, np.float64) @ rotation_matrix(orientation).T + np.asarray(centre, np.float64)
    return posed.astype(np.float32), faces


def marker_shape(marker):
    """The rerun archetype that draws one part of a collider (a visualization_msgs Marker of ~/colliders) in its
    own frame, or None for a mesh whose file is not here."""
    from visualization_msgs.msg import Marker
    color, size = [160, 165, 180, 150], marker.scale
    half = [0.5 * size.x, 0.5 * size.y, 0.5 * size.z]
    if marker.type == Marker.SPHERE:
        return rr.Ellipsoids3D(half_sizes=[half], colors=color, fill_mode='solid')
    if marker.type == Marker.CUBE:
        return rr.Boxes3D(half_sizes=[half], colors=color, fill_mode='solid')
    if marker.type == Marker.CYLINDER:
        return rr.Cylinders3D(lengths=[size.z], radii=[half[0]], colors=color, fill_mode='solid')
    from slime_ros.topics.messages import local_path
    try:
        vertices, faces = file_mesh(local_path(marker.mesh_resource))
    except (OSError, ValueError):
        return None
    return rr.Mesh3D(vertex_positions=size.x * vertices, triangle_indices=faces, albedo_factor=color)


class RerunRecorder:
    def __init__(self, path, speed_scale=1.0, app_id='slime_ros', colliders=(), views=()):
        """`colliders`: the names of the scene's colliders (a plot of each one's force); `views`: the run's
        outputs.view_keys (the layout shows its surface and camera)."""
        if speed_scale <= 0:
            raise ValueError(f'speed_scale must be positive, got {speed_scale}')
        self.path = path
        self.speed_scale = speed_scale
        os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
        self._rec = rr.RecordingStream(app_id)
        self._rec.save(path, default_blueprint=layout(colliders, views))
        self._drawn = set()  # collider parts whose shape is logged
        self._materials = ()  # the material names the annotation context holds
        self.finished = False
        self._episode = None  # the episode number on its timeline, once there is a second one (episode())

    def _at(self, step, t):
        self._rec.set_time('step', sequence=int(step))
        self._rec.set_time('sim_time', duration=float(t))
        if self._episode is not None:
            self._rec.set_time('episode', sequence=self._episode)

    def episode(self, number, step, t):
        """Episode `number` starts at this step and time (both counted over the whole run): a line in the
        `episodes` text log, and every later entity on the `episode` timeline too."""
        self._episode = int(number)
        self._at(step, t)
        self._rec.log('episodes', rr.TextLog(f'episode {number} starts (a reset) at step {step}, {t:.4g} s'))

    def bytes_written(self):
        return os.path.getsize(self.path) if os.path.exists(self.path) else 0

    def points(self, step, t, positions, speed, radius, material=None, names=()):
        """The slime coloured by speed; with several material names, also `slime/materials`: the same points
        by material (class ids, each named and coloured by an annotation context), outside the layout's view."""
        self._at(step, t)
        xyz = np.asarray(positions, np.float32)
        self._rec.log('slime/points', rr.Points3D(xyz, radii=radius, colors=speed_colors(speed, self.speed_scale)))
        if material is None or len(names) < 2:
            return
        if tuple(names) != self._materials:
            self._materials = tuple(names)
            self._rec.log('slime/materials', rr.AnnotationContext(
                [rr.AnnotationInfo(id=k, label=name, color=MATERIAL_COLORS[k % len(MATERIAL_COLORS)])
                 for k, name in enumerate(names)]), static=True)
        self._rec.log('slime/materials', rr.Points3D(xyz, radii=radius, class_ids=np.asarray(material, np.uint16)))

    def scalars(self, step, t, **values):
        self._at(step, t)
        for name, value in values.items():
            self._rec.log(f'metrics/{name}', rr.Scalars(float(value)))

    def colliders(self, step, t, markers=None, wrenches=None):
        """The colliders after a step: each part of ~/colliders' MarkerArray at its pose (its shape logged once,
        static), and {name: (force, torque)} plotted."""
        self._at(step, t)
        for m in markers.markers if markers is not None else ():
            entity = f'colliders/{m.ns}/{m.id}'
            if entity not in self._drawn:
                self._drawn.add(entity)
                shape = marker_shape(m)
                if shape is not None:
                    self._rec.log(entity, shape, static=True)
            q, p = m.pose.orientation, m.pose.position
            self._rec.log(entity, rr.Transform3D(translation=[p.x, p.y, p.z],
                                                 quaternion=rr.Quaternion(xyzw=[q.x, q.y, q.z, q.w])))
        for name, (force, torque) in (wrenches or {}).items():
            self._rec.log(f'wrench/{name}/force', rr.Scalars(np.asarray(force, np.float64)))
            self._rec.log(f'wrench/{name}/torque', rr.Scalars(np.asarray(torque, np.float64)))

    def surface(self, step, t, surface):
        """The slime's surface (solver.surface.Surface), shaded, each vertex coloured by its speed."""
        self.surface_mesh(step, t, surface.vertices, surface.faces, speed_colors(surface.speed, self.speed_scale))

    def surface_mesh(self, step, t, vertices, faces, colours=None):
        """A surface as (vertices, faces) and colours per vertex (RGB(A), uint8 or float in [0, 1]; None: plain)."""
        self._at(step, t)
        self._rec.log('slime/surface', rr.Mesh3D(vertex_positions=np.asarray(vertices, np.float32),
                                                 triangle_indices=np.asarray(faces, np.uint32),
                                                 vertex_colors=colours))

    def camera(self, step, t, image):
        """The depth camera (solver.surface.views.DepthImage): its pose and pinhole (the 3D view draws its frustum),
        and the depth image (the 2D view; the layout keeps its points out of the 3D view)."""
        self._at(step, t)
        k, q = image.intrinsics, image.orientation
        self._rec.log('camera', rr.Transform3D(translation=image.position,
                                               quaternion=rr.Quaternion(xyzw=[q[1], q[2], q[3], q[0]])))
        # rerun puts a pixel's centre at +0.5, ROS's CameraInfo at its integer coordinates
        self._rec.log('camera', rr.Pinhole(focal_length=[k.fx, k.fy], principal_point=[k.cx + 0.5, k.cy + 0.5],
                                           width=k.width, height=k.height, camera_xyz=rr.ViewCoordinates.RDF))
        self._rec.log('camera/depth', rr.DepthImage(np.nan_to_num(image.depth, nan=0.0), meter=1.0))

    def keyframe(self, step, t, positions, radius, mesh=None, body=None):
        """The keyframe's particles, and its (vertices, faces) mesh if given (else an earlier one is cleared);
        under keyframe/body_<k> for one that steers body k."""
        self._at(step, t)
        path = _keyframe_path(body)
        self._rec.log(f'{path}/points', rr.Points3D(np.asarray(positions, np.float32), radii=radius,
                                                    colors=[120, 200, 120]))
        if mesh is None:
            self._rec.log(f'{path}/mesh', rr.Clear(recursive=False))
            return
        vertices, faces = mesh
        self._rec.log(f'{path}/mesh', rr.Mesh3D(vertex_positions=vertices, triangle_indices=faces,
                                                albedo_factor=[120, 200, 120, 90]))

    def keyframe_released(self, step, t, body=None):
        """The keyframe is no longer steered to: its particles and mesh leave the view."""
        self._at(step, t)
        self._rec.log(_keyframe_path(body), rr.Clear(recursive=True))

    def finish(self):
        if self.finished:
            return
        self.finished = True
        self._rec.flush()
        self._rec.disconnect()
