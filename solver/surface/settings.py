"""The scene's `surface` and `camera` blocks: what the slime looks like as a mesh, and the depth camera that
sees it (a camera can also come from a file of its own: sim_node's camera_file, slime-sim --camera). Schema
only, so that loading a scene imports neither splashsurf nor the rasteriser."""
from ..schema import Field, Section, check_section, read_yaml

SURFACE = Section('the slime as a surface: a closed triangle mesh per piece, reconstructed from the particles '
                  '(splashsurf), published by sim_node on ~/surface, recorded, and written by slime-sim --surface', {
    'rate': Field('float', 'reconstructions per simulated second (sim_node: the default of its surface_rate '
                  'parameter; slime-sim --surface)', 10.0, low=0.0, open_low=True, high=1000.0),
    'cell': Field('float', "the marching-cubes grid's cell, in spacings (finer: closer to the particles, "
                  'slower)', 0.75, low=0.1, high=4.0, tested=(0.5, 0.75)),
    'smoothing': Field('float', "the SPH colour field's smoothing length, in spacings", 1.0, low=0.5, high=4.0),
    'iso': Field('float', 'the iso value of the colour field the surface is drawn at', 0.5, low=0.05, high=0.95),
    'smoothing_iterations': Field('int', 'weighted Laplacian smoothing passes over the mesh (0: none; many shrink '
                                  'a small body)', 5, low=0, high=500),
    'max_faces': Field('int', 'face budget: a mesh over it is reconstructed on a coarser grid (0: no budget)',
                       100000, low=0),
}, optional=True)

NOISE = Section('depth noise: a Gaussian of standard deviation sigma + per_metre2 z^2, and dropped pixels', {
    'sigma': Field('float', 'constant part of the standard deviation, m', 0.0, low=0.0, high=1.0),
    'per_metre2': Field('float', 'part growing with the depth squared, m per m^2', 0.0, low=0.0, high=1.0),
    'dropout': Field('float', 'share of hit pixels set to NaN', 0.0, low=0.0, high=1.0),
    'seed': Field('int', 'seed of the noise (the same seed, the same images)', 0, low=0),
})

CAMERA = Section('a simulated depth camera looking at the slime (its surface, reconstructed at the camera\'s '
                 'rate): sim_node publishes sensor_msgs/Image (32FC1, metres, NaN where nothing is hit) and '
                 'CameraInfo, optionally a PointCloud2 of what it sees, in its optical frame (+z forward, +x '
                 'right, +y down)', {
    'position': Field('vec3', 'where the camera is, m (world)'),
    'look_at': Field('vec3', 'the point it looks at (world); or give orientation', None, nullable=True),
    'up': Field('vec3', 'with look_at: the world direction that is up in the image (looking straight down, give '
                'another, e.g. [0, 1, 0])', (0.0, 0.0, 1.0)),
    'orientation': Field('vec4', 'its rotation world <- optical frame, quaternion [w, x, y, z]; or give look_at',
                         None, nullable=True),
    'width': Field('int', 'image width, pixels', 320, low=1),
    'height': Field('int', 'image height, pixels', 240, low=1),
    'fx': Field('float', 'focal length along x, pixels', 277.0, low=0.0, open_low=True),
    'fy': Field('float', 'focal length along y, pixels', 277.0, low=0.0, open_low=True),
    'cx': Field('float', 'principal point x, pixels (null: the image centre, (width - 1) / 2: pixel centres are '
                'at whole coordinates, as in CameraInfo)', None, nullable=True),
    'cy': Field('float', 'principal point y, pixels (null: the image centre, (height - 1) / 2)', None,
                nullable=True),
    'near': Field('float', 'nearest depth seen, m', 0.05, low=0.0, open_low=True),
    'far': Field('float', 'furthest depth seen, m', 10.0, low=0.0, open_low=True),
    'rate': Field('float', 'images per simulated second', 10.0, low=0.0, open_low=True, high=1000.0),
    'points': Field('bool', 'also publish the visible surface as a PointCloud2 in the camera frame', False),
    'frame_id': Field('str', 'the optical frame its image and points are stamped in', 'slime_camera'),
    'noise': NOISE,
}, optional=True)


def scene_surface_rate(scene, default):
    """The scene's surface.rate, or `default` for a scene without a surface block."""
    return scene.surface.rate if scene.surface is not None else default


def load_camera(path):
    """A camera file: a YAML mapping of CAMERA's keys (config/cameras/); SceneError naming the file and key."""
    return check_section(read_yaml(path, 'camera file', 'config/cameras/'), CAMERA, path, 'camera')
