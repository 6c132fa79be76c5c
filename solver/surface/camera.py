"""A simulated depth camera: the depth image of a triangle mesh, and a sensor's noise on it.

Frames and pixels follow ROS. The camera's own frame is the optical frame of
REP 103 (+z forward, +x right and +y down in the image); its pose is the
rotation world <- optical, a quaternion [w, x, y, z], and its position in the
world. The intrinsics are those of sensor_msgs/CameraInfo (OpenCV's): pixel
(u, v) has its centre at integer coordinates, so its ray goes through
((u - cx) / fx, (v - cy) / fy, 1) and a centred principal point is
cx = (width - 1) / 2. Depth is the optical z of the nearest surface along
the ray, in metres (not the distance along the ray), NaN where the ray meets
nothing between near and far.

The rasteriser is homogeneous (Olano and Greer 1997): a pixel is inside a
triangle when its ray's three edge functions d . (a x b) agree in sign, with
a, b, c the vertices in the camera frame; its depth is the exact ray-plane
intersection. Nothing is projected through a division by z, so a triangle
crossing the near plane, or reaching behind the camera, needs no clipping:
the pixels whose hit lies nearer than near are left out one by one, and the
triangle's screen extent is that of its part beyond near. An edge's function
is the same number, negated, in the two triangles that share it, and points
on an edge count as inside both: a closed mesh shows no cracks. Both faces of
a triangle are seen (no back-face culling); the nearest hit wins.
"""
import math
import numbers
from dataclasses import dataclass

import numba
import numpy as np
from numba import njit, prange

from ..rotation import rotation_matrix

MAX_PIXELS = 4096 * 4096  # a larger image is refused
UNIT = 1e-3  # a pose's quaternion may be this far off norm 1 (it is normalised)
PARALLEL = 1e-6  # look_at: sin(view, up) below this is parallel


class CameraError(ValueError):
    """A camera setting that cannot be used; names the key and the way out."""


def _real(value):
    return isinstance(value, numbers.Real) and not isinstance(value, bool) and math.isfinite(value)


@dataclass(frozen=True)
class Intrinsics:
    """A pinhole camera as sensor_msgs/CameraInfo gives it (pixels), with the range it measures (m); checked
    when made, so that every Intrinsics can be rendered."""
    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    near: float = 0.05  # m; depths outside [near, far] are NaN
    far: float = 10.0

    def __post_init__(self):
        for key in ('width', 'height'):
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 1:
                raise CameraError(f'{key} = {value!r}: must be a whole number of pixels, 1 or more; set {key} to '
                                  f'the image {key} (as in its sensor_msgs/CameraInfo)')
        if self.width * self.height > MAX_PIXELS:
            raise CameraError(f'width x height = {self.width} x {self.height}: a huge image, over {MAX_PIXELS} '
                              'pixels (4096 x 4096); lower width and height (and fx, fy, cx, cy with them)')
        for key in ('fx', 'fy'):
            value = getattr(self, key)
            if not _real(value) or value <= 0:
                raise CameraError(f'{key} = {value!r}: a zero, negative or unknown focal length; {key} must be a '
                                  'finite number > 0 (pixels): set it to the focal length in pixels (K['
                                  f'{0 if key == "fx" else 4}] of the camera\'s sensor_msgs/CameraInfo)')
        for key in ('cx', 'cy'):
            value = getattr(self, key)
            if not _real(value):
                centred = '(width - 1) / 2' if key == 'cx' else '(height - 1) / 2'
                raise CameraError(f'{key} = {value!r}: the principal point must be a finite number (pixels); set '
                                  f'{key} to {centred} for a centred one')
        if not _real(self.near) or self.near <= 0:
            raise CameraError(f'near = {self.near!r}: must be a finite distance > 0 (m); set near to the nearest '
                              'depth the camera measures, e.g. 0.05')
        if not _real(self.far) or self.far <= self.near:
            raise CameraError(f'far = {self.far!r}: must be a finite distance beyond near = {self.near!r} (m); set '
                              'far to the furthest depth the camera measures, e.g. 10')


def check_intrinsics(width, height, fx, fy, cx, cy, near=0.05, far=10.0):
    """The Intrinsics of settings as a user gives them (a width of 640.0 is one of 640), or CameraError naming
    the first that cannot be used, its valid range and what to set."""
    def whole(value):
        real = isinstance(value, numbers.Real) and not isinstance(value, bool)
        return int(value) if real and float(value).is_integer() else value

    def real(value):
        return float(value) if isinstance(value, numbers.Real) and not isinstance(value, bool) else value

    return Intrinsics(whole(width), whole(height), *(real(v) for v in (fx, fy, cx, cy, near, far)))


def _floats(key, value, shape, what):
    """value as a finite float64 array of this shape, or CameraError: "key value: must be what"."""
    try:
        a = np.asarray(value, dtype=np.float64)
        ok = a.shape == shape and np.isfinite(a).all()
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise CameraError(f'{key} {value.tolist() if isinstance(value, np.ndarray) else value!r}: must be {what}')
    return a


def check_pose(position, orientation):
    """(position, orientation) as float64 arrays, the orientation normalised; CameraError unless the position
    is three finite numbers and the orientation a finite quaternion [w, x, y, z] of norm 1 (within UNIT)."""
    p = _floats('position', position, (3,),
                "three finite numbers (m, in the world frame): give the camera's position")
    q = _floats('orientation', orientation, (4,), 'a quaternion [w, x, y, z] of four finite numbers: give the '
                'rotation world <- optical frame, e.g. from look_at')
    norm = float(np.linalg.norm(q))
    if abs(norm - 1.0) > UNIT:
        raise CameraError(f'orientation {q.tolist()}: its norm is {norm:.6g}, not 1 (within {UNIT:g}); give a unit '
                          'quaternion [w, x, y, z] (normalise it, or make it with look_at)')
    return p, q / norm


def _quaternion(r):
    """The unit quaternion [w, x, y, z] of rotation matrix r (Shepperd: from its largest component, stably)."""
    t = np.trace(r)
    if t > 0:
        s = 2.0 * math.sqrt(1.0 + t)
        q = [0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s]
    elif r[0, 0] >= r[1, 1] and r[0, 0] >= r[2, 2]:
        s = 2.0 * math.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2])
        q = [(r[2, 1] - r[1, 2]) / s, 0.25 * s, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s]
    elif r[1, 1] >= r[2, 2]:
        s = 2.0 * math.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2])
        q = [(r[0, 2] - r[2, 0]) / s, (r[0, 1] + r[1, 0]) / s, 0.25 * s, (r[1, 2] + r[2, 1]) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1])
        q = [(r[1, 0] - r[0, 1]) / s, (r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, 0.25 * s]
    q = np.array(q)
    return q / np.linalg.norm(q)


def look_at(position, target, up=(0.0, 0.0, 1.0)):
    """The orientation [w, x, y, z] (world <- optical) of a camera at position looking at target, turned about
    its view so that up (world) points as near to up in its image (-y) as it can; CameraError if target is
    position or the view is parallel to up."""
    p = _floats('position', position, (3,), 'three finite numbers (m, in the world frame)')
    t = _floats('target', target, (3,), 'three finite numbers (m, in the world frame)')
    u = _floats('up', up, (3,), 'three finite numbers (a direction in the world frame)')
    forward = t - p
    dist = float(np.linalg.norm(forward))
    if dist == 0.0:
        raise CameraError(f'target {t.tolist()}: is the camera position itself; give a target the camera looks at')
    forward /= dist
    right = np.cross(forward, u)
    s = float(np.linalg.norm(right))
    if not s > PARALLEL * float(np.linalg.norm(u)):
        raise CameraError(f'up {u.tolist()}: the view from {p.tolist()} to {t.tolist()} is parallel to it, so it '
                          'cannot say which way is up in the image; give another up (e.g. (1, 0, 0) looking straight '
                          'down)')
    right /= s
    return _quaternion(np.column_stack([right, np.cross(forward, right), forward]))


@njit(cache=True, inline='always')
def _to_camera(vertices, i, rot, position):
    """Vertex i in the optical frame: rot^T (p - position)."""
    d0 = vertices[i, 0] - position[0]
    d1 = vertices[i, 1] - position[1]
    d2 = vertices[i, 2] - position[2]
    return (rot[0, 0] * d0 + rot[1, 0] * d1 + rot[2, 0] * d2,
            rot[0, 1] * d0 + rot[1, 1] * d1 + rot[2, 1] * d2,
            rot[0, 2] * d0 + rot[1, 2] * d1 + rot[2, 2] * d2)


@njit(cache=True, inline='always')
def _cross(a0, a1, a2, b0, b1, b2):
    """a x b; exactly -(b x a) in floating point too, which keeps a shared edge's function the same number."""
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@njit(cache=True, inline='always')
def _widen(box, x, y):
    return min(box[0], x), max(box[1], x), min(box[2], y), max(box[3], y)


@njit(cache=True, inline='always')
def _corners(p0, p1, p2, q0, q1, q2, r0, r1, r2, near, box):
    """box (x/z, y/z bounds) widened to the corners that vertex p gives the part of triangle pqr beyond near:
    p itself if it is beyond, else where its edges to q and r cross near (for those that do)."""
    if p2 >= near:
        return _widen(box, p0 / p2, p1 / p2)
    if q2 >= near:
        s = (near - p2) / (q2 - p2)
        box = _widen(box, (p0 + s * (q0 - p0)) / near, (p1 + s * (q1 - p1)) / near)
    if r2 >= near:
        s = (near - p2) / (r2 - p2)
        box = _widen(box, (p0 + s * (r0 - p0)) / near, (p1 + s * (r1 - p1)) / near)
    return box


@njit(cache=True, parallel=True)
def _render(vertices, faces, rot, position, fx, fy, cx, cy, near, far, bands, depth):
    """depth (height x width, float32) <- the nearest hit's optical z in [near, far] at every pixel, NaN where
    none. Rows are cut into `bands`, each drawn by one thread from all the triangles: a thread writes its own
    rows only, and the image does not depend on the band count."""
    height, width = depth.shape
    ifx, ify = 1.0 / fx, 1.0 / fy
    for band in prange(bands):
        top, bottom = band * height // bands, (band + 1) * height // bands
        depth[top:bottom, :] = np.inf
        for f in range(faces.shape[0]):
            a0, a1, a2 = _to_camera(vertices, faces[f, 0], rot, position)
            b0, b1, b2 = _to_camera(vertices, faces[f, 1], rot, position)
            c0, c1, c2 = _to_camera(vertices, faces[f, 2], rot, position)
            if max(a2, b2, c2) < near or min(a2, b2, c2) > far:
                continue
            box = (np.inf, -np.inf, np.inf, -np.inf)
            box = _corners(a0, a1, a2, b0, b1, b2, c0, c1, c2, near, box)
            box = _corners(b0, b1, b2, c0, c1, c2, a0, a1, a2, near, box)
            box = _corners(c0, c1, c2, a0, a1, a2, b0, b1, b2, near, box)
            ulo = max(np.floor(fx * box[0] + cx), 0.0)
            uhi = min(np.ceil(fx * box[1] + cx), width - 1.0)
            vlo = max(np.floor(fy * box[2] + cy), float(top))
            vhi = min(np.ceil(fy * box[3] + cy), bottom - 1.0)
            if not (ulo <= uhi and vlo <= vhi):
                continue
            n0, n1, n2 = _cross(b0 - a0, b1 - a1, b2 - a2, c0 - a0, c1 - a1, c2 - a2)
            na = n0 * a0 + n1 * a1 + n2 * a2  # z = na / (n . d) on the ray d = (x, y, 1)
            if na == 0.0:
                continue  # the plane goes through the camera: seen edge-on
            ea0, ea1, ea2 = _cross(b0, b1, b2, c0, c1, c2)
            eb0, eb1, eb2 = _cross(c0, c1, c2, a0, a1, a2)
            ec0, ec1, ec2 = _cross(a0, a1, a2, b0, b1, b2)
            for v in range(int(vlo), int(vhi) + 1):
                y = (v - cy) * ify
                ra, rb, rc, rn = ea1 * y + ea2, eb1 * y + eb2, ec1 * y + ec2, n1 * y + n2
                for u in range(int(ulo), int(uhi) + 1):
                    x = (u - cx) * ifx
                    ea, eb, ec = ea0 * x + ra, eb0 * x + rb, ec0 * x + rc
                    if min(ea, eb, ec) >= 0.0 or max(ea, eb, ec) <= 0.0:  # the line through d meets the triangle
                        nd = n0 * x + rn
                        if nd != 0.0:
                            z = na / nd  # < 0: the line meets the triangle behind the camera
                            if near <= z <= far and z < depth[v, u]:
                                depth[v, u] = z
        for v in range(top, bottom):
            for u in range(width):
                if depth[v, u] == np.inf:
                    depth[v, u] = np.nan


@njit(cache=True)
def _mesh_problem(vertices, faces):
    """0: the mesh can be drawn; 1: a vertex is not finite; 2: a face names a vertex that is not there."""
    for i in range(vertices.shape[0]):
        for k in range(3):
            if not math.isfinite(vertices[i, k]):
                return 1
    for f in range(faces.shape[0]):
        for k in range(3):
            if faces[f, k] < 0 or faces[f, k] >= vertices.shape[0]:
                return 2
    return 0


def render_depth(vertices, faces, position, orientation, intr, depth_out=None):
    """The depth image (height x width, float32, m; NaN: no hit in [near, far]) of the mesh (vertices V x 3,
    world frame; faces F x 3 vertex indices) seen by a camera at this pose (see check_pose) with intrinsics
    intr. Written into depth_out if given (a float32 array of that shape), so that a node drawing at a fixed
    rate allocates no image; float64 vertices and int64 faces are used as they are, others are copied."""
    position, orientation = check_pose(position, orientation)
    vertices = np.ascontiguousarray(vertices, dtype=np.float64).reshape(-1, 3)
    faces = np.ascontiguousarray(faces, dtype=np.int64).reshape(-1, 3)
    problem = _mesh_problem(vertices, faces)
    if problem:
        raise ValueError('the mesh has a vertex that is not finite' if problem == 1 else
                         f'the mesh has a face naming a vertex outside 0..{len(vertices) - 1}')
    shape = (intr.height, intr.width)
    if depth_out is None:
        depth_out = np.empty(shape, np.float32)
    elif not isinstance(depth_out, np.ndarray) or depth_out.dtype != np.float32 or depth_out.shape != shape:
        raise CameraError(f'depth_out: must be a float32 array of shape {shape} (height, width); pass one of '
                          'those, or None for a new image')
    _render(vertices, faces, rotation_matrix(orientation), position, intr.fx, intr.fy, intr.cx, intr.cy,
            intr.near, intr.far, numba.get_num_threads(), depth_out)
    return depth_out


def points_in_camera(depth, intr):
    """The finite pixels of depth back-projected to (x, y, z) in the optical frame (M x 3, float32, m), row by
    row."""
    if depth.shape != (intr.height, intr.width):
        raise CameraError(f'depth: shape {depth.shape} is not (height, width) = {(intr.height, intr.width)}; '
                          'pass the image rendered with these intrinsics')
    v, u = np.nonzero(np.isfinite(depth))
    z = depth[v, u].astype(np.float64)
    return np.column_stack([(u - intr.cx) / intr.fx * z, (v - intr.cy) / intr.fy * z, z]).astype(np.float32)


@dataclass(frozen=True)
class Noise:
    """A depth sensor's noise: Gaussian along z with standard deviation sigma + per_metre2 z^2, and dropout.

    The z^2 growth is that of triangulating sensors (structured light, stereo: depth comes from a disparity
    f b / z, so a disparity error moves z by z^2 / (f b) times it); ToF sensors grow more slowly and are
    nearer a constant sigma. Nguyen, Izadi and Lovell (2012) fit a Kinect v1 as 0.0012 + 0.0019 (z - 0.4)^2 m;
    sigma = 0.0004 and per_metre2 = 0.0015 are within 8% of it over 1-3 m. Dropout sets each hit pixel to
    NaN with probability `dropout`, independently (a real sensor loses edges and dark or shiny surfaces more)."""
    sigma: float = 0.0       # m
    per_metre2: float = 0.0  # m per m^2
    dropout: float = 0.0     # share of hit pixels set to NaN
    seed: int = 0            # for the caller's np.random.default_rng, drawn from once per run

    def __post_init__(self):
        for key in ('sigma', 'per_metre2'):
            value = getattr(self, key)
            if not _real(value) or value < 0:
                raise CameraError(f'{key} = {value!r}: must be a finite number >= 0; set it to 0 for no noise')
        if not _real(self.dropout) or not 0.0 <= self.dropout <= 1.0:
            raise CameraError(f'dropout = {self.dropout!r}: is a share of pixels, in [0, 1]; set it to 0 for none')
        if isinstance(self.seed, bool) or not isinstance(self.seed, numbers.Integral) or self.seed < 0:
            raise CameraError(f'seed = {self.seed!r}: must be a whole number >= 0; give one such as 0')


def add_noise(depth, noise, rng):
    """Add noise to depth in place, drawing from rng (an np.random.Generator): the normal part first (if any),
    then dropout (if any). NaN stays NaN; a noisy depth is not clipped to [near, far]. With no noise at all
    the array is not touched."""
    if noise.sigma == 0.0 and noise.per_metre2 == 0.0 and noise.dropout == 0.0:
        return
    hit = np.isfinite(depth)
    z = depth[hit].astype(np.float64)
    if noise.sigma > 0.0 or noise.per_metre2 > 0.0:
        z += rng.standard_normal(z.size) * (noise.sigma + noise.per_metre2 * z * z)
    if noise.dropout > 0.0:
        z[rng.random(z.size) < noise.dropout] = np.nan
    depth[hit] = z
