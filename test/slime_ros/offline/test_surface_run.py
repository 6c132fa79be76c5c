"""slime-sim --surface with a camera: the meshes on disk, the ~/surface markers and the depth images in the MCAP
log (read back with the official mcap_ros2 reader), and the rerun file (verified, read back, its layout showing
the surface with the particles hidden), also when converted from the log."""
import numpy as np
import pytest
import trimesh
import yaml
from mcap_ros2.reader import read_ros2_messages
from simhelpers import rerun_verify, rrd_rows

from slime_ros.logs import mcap_log
from slime_ros.offline import runner
from slime_ros.offline.surface_files import read_surfaces
from slime_ros.topics.surface_messages import decoded_mesh

D = 0.01
SCENE = {'name': 'watched', 'spacing': D, 'alpha': 0.2, 'bodies': [{'shape': 'sphere', 'center': [0.0, 0.0, 0.08], 'radius': 0.05}],
         'time': {'dt': 1 / 60, 'steps': 30},
         'effects': {'sph': {}, 'shape_matching': {'lag_time': 0.1},  # no gravity: it holds its volume
                     'boundary': {'box': {'min': [-0.3, -0.3, 0.0], 'max': [0.3, 0.3, 0.6]}}}}
CAMERA = {'position': [0.0, -0.35, 0.12], 'look_at': [0.0, 0.0, 0.05], 'width': 64, 'height': 48, 'fx': 55.0,
          'fy': 55.0, 'rate': 10.0, 'points': True}


def watertight(vertices, faces):
    return trimesh.Trimesh(vertices, faces, process=False)


@pytest.fixture(scope='module')
def run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp('surface')
    (tmp / 'watched.yaml').write_text(yaml.safe_dump(SCENE))
    (tmp / 'camera.yaml').write_text(yaml.safe_dump(CAMERA))
    assert runner.main([str(tmp / 'watched.yaml'), '--out', str(tmp / 'o'), '--no-progress', '--surface',
                        '--surface-rate', '10', '--camera', str(tmp / 'camera.yaml'), '--mcap', str(tmp / 'run.mcap'),
                        '--rrd', str(tmp / 'run.rrd')]) == 0
    count = len(np.load(tmp / 'o' / 'trajectory.npz')['positions'][0])
    return tmp, count


def test_the_surfaces_on_disk_are_closed_and_hold_the_body(run):
    tmp, count = run
    surfaces = read_surfaces(tmp / 'o' / 'surfaces.npz')
    assert [s[0] for s in surfaces] == [1, 6, 12, 18, 24, 30]
    for _, _, vertices, faces in surfaces:
        mesh = watertight(vertices, faces)
        assert mesh.is_watertight and abs(mesh.volume / (count * D ** 3) - 1.0) < 0.1


def test_the_log_has_the_surface_markers_and_the_depth_camera(run):
    tmp, count = run
    surfaces = read_surfaces(tmp / 'o' / 'surfaces.npz')
    markers = [m.ros_msg for m in read_ros2_messages(str(tmp / 'run.mcap'), topics=['/slime_sim/surface'])]
    assert len(markers) == len(surfaces)
    for marker, (_, _, _, faces) in zip(markers, surfaces):
        assert marker.type == 11 and marker.header.frame_id == 'world'  # TRIANGLE_LIST
        vertices, got, colours = decoded_mesh(marker)
        mesh = watertight(vertices, got)
        assert len(got) == len(faces) and mesh.is_watertight
        assert abs(mesh.volume / (count * D ** 3) - 1.0) < 0.1 and colours.shape == (len(vertices), 4)
    depth = [m.ros_msg for m in read_ros2_messages(str(tmp / 'run.mcap'), topics=['/slime_sim/camera/depth'])]
    info = [m.ros_msg for m in read_ros2_messages(str(tmp / 'run.mcap'), topics=['/slime_sim/camera/camera_info'])]
    points = [m.ros_msg for m in read_ros2_messages(str(tmp / 'run.mcap'), topics=['/slime_sim/camera/points'])]
    pose = [m.ros_msg for m in read_ros2_messages(str(tmp / 'run.mcap'), topics=['/slime_sim/camera/pose'])]
    assert len(depth) == len(info) == len(points) == len(pose) == 6
    image = np.frombuffer(bytes(depth[-1].data), '<f4').reshape(48, 64)
    assert depth[-1].encoding == '32FC1' and np.isnan(image).any() and np.isfinite(image).sum() > 50
    assert 0.25 < np.nanmin(image) < 0.35  # the ball's near side from 0.35 m, less its radius
    assert info[-1].k[0] == 55.0 and info[-1].k[2] == 31.5 and info[-1].header.frame_id == 'slime_camera'  # centred
    assert points[-1].width == np.isfinite(image).sum() and pose[-1].pose.position.y == pytest.approx(-0.35)


def test_the_rerun_file_shows_the_surface_and_hides_the_particles(run, tmp_path):
    from rerun.chunk import RrdReader
    tmp, _ = run
    passed, printed = rerun_verify(tmp / 'run.rrd', tmp_path)
    assert passed, printed
    rows = rrd_rows(tmp / 'run.rrd')
    assert '/slime/surface' in rows and '/camera/depth' in rows
    meshes = [b for b in rows['/slime/surface'] if 'Mesh3D:vertex_positions' in b.schema.names]
    assert sum(b.num_rows for b in meshes) == 6
    reader = RrdReader(str(tmp / 'run.rrd'))
    (blueprint,) = reader.blueprints()
    hidden, origins = [], []
    for chunk in reader.stream(store=blueprint).collect().stream():
        batch = chunk.to_record_batch()
        if 'EntityBehavior:visible' in batch.schema.names:
            hidden += [chunk.entity_path for row in batch.column('EntityBehavior:visible').to_pylist() if row == [False]]
        if 'ViewBlueprint:space_origin' in batch.schema.names:
            origins += [v for row in batch.column('ViewBlueprint:space_origin').to_pylist() for v in row]
    assert any('/overrides/slime/points' in path for path in hidden), hidden  # the 3D view's override
    assert '/camera' in origins


def test_the_log_converts_to_rerun_with_the_surface_and_the_camera(run, tmp_path):
    tmp, _ = run
    out = tmp_path / 'converted.rrd'
    mcap_log.to_rerun(str(tmp / 'run.mcap'), str(out))
    rows = rrd_rows(out)
    meshes = [b for b in rows['/slime/surface'] if 'Mesh3D:vertex_positions' in b.schema.names]
    assert sum(b.num_rows for b in meshes) == 6 and '/camera/depth' in rows


@pytest.mark.parametrize('keys,reason', [({'fx': 0.0}, 'camera.fx'), ({'look_at': CAMERA['position']}, 'target'),
                                         ({'far': 0.01}, 'far')])
def test_a_bad_camera_file_is_refused_naming_the_file_and_the_key(tmp_path, capsys, keys, reason):
    (tmp_path / 'watched.yaml').write_text(yaml.safe_dump(SCENE))
    (tmp_path / 'camera.yaml').write_text(yaml.safe_dump({**CAMERA, **keys}))
    code = runner.main([str(tmp_path / 'watched.yaml'), '--out', str(tmp_path / 'o'), '--no-progress', '--camera',
                        str(tmp_path / 'camera.yaml'), '--mcap', str(tmp_path / 'run.mcap')])
    err = capsys.readouterr().err
    assert code == 2 and reason in err and 'camera.yaml' in err, err


def test_surfaces_as_ply_files_are_read_back_by_trimesh(tmp_path):
    (tmp_path / 'watched.yaml').write_text(yaml.safe_dump({**SCENE, 'time': {'dt': 1 / 60, 'steps': 7}}))
    assert runner.main([str(tmp_path / 'watched.yaml'), '--out', str(tmp_path / 'o'), '--no-progress',
                        '--surface', 'ply', '--surface-rate', '10']) == 0
    files = sorted((tmp_path / 'o' / 'surfaces').iterdir())
    assert [f.name for f in files] == ['step_000001.ply', 'step_000006.ply']
    mesh = trimesh.load(files[-1])
    assert mesh.is_watertight and len(mesh.faces) > 100


def test_a_scene_camera_renders_only_where_its_images_are_recorded(tmp_path):
    (tmp_path / 'watched.yaml').write_text(yaml.safe_dump({**SCENE, 'camera': CAMERA, 'time': {'dt': 1 / 60,
                                                                                              'steps': 6}}))
    assert runner.main([str(tmp_path / 'watched.yaml'), '--out', str(tmp_path / 'o'), '--no-progress',
                        '--surface']) == 0
    import json
    assert 'images' not in json.loads((tmp_path / 'o' / 'summary.json').read_text())['views']
