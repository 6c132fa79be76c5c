"""The slime as a surface and a depth camera on sim_node: ~/surface markers that decode into the closed body,
depth images of it with their CameraInfo and pose, a camera moved by another node (a bad pose refused with a
reason), surface_rate live, and a node without either publishing none of it."""
import math

import numpy as np
import trimesh
import yaml
from geometry_msgs.msg import PoseStamped
from sensor_msgs.msg import CameraInfo, Image
from std_msgs.msg import String
from visualization_msgs.msg import Marker

from rosgraph import Inbox, set_parameter, spin_until, statuses
from simhelpers import rrd_rows
from slime_ros.topics.camera_messages import image_to_array
from slime_ros.topics.outputs import LATCHED
from slime_ros.topics.surface_messages import decoded_mesh

CAMERA = {'position': [0.0, -0.3, 0.06], 'look_at': [0.0, 0.0, 0.04], 'width': 64, 'height': 48, 'fx': 55.0,
          'fy': 55.0, 'rate': 50.0}


def camera_file(tmp_path, **keys):
    path = tmp_path / 'camera.yaml'
    path.write_text(yaml.safe_dump({**CAMERA, **keys}))
    return f'camera_file:={path}'


def test_surfaces_and_depth_images_come_out_and_decode(ros, sim_node, tmp_path):
    surfaces = Inbox(ros, Marker, '/slime_sim/surface')
    depth = Inbox(ros, Image, '/slime_sim/camera/depth')
    info = Inbox(ros, CameraInfo, '/slime_sim/camera/camera_info')
    sim_node('surface_rate:=20.0', camera_file(tmp_path))
    assert spin_until(ros, lambda: len(surfaces.items) >= 3 and depth.items and info.items)
    vertices, faces, _ = decoded_mesh(surfaces.items[0])  # the first: the ball before it lands and spreads thin
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    assert mesh.is_watertight and 0.85 < mesh.volume / (257 * 1e-6) < 1.15  # the small ball: 257 particles
    assert all(trimesh.Trimesh(*decoded_mesh(m)[:2], process=False).is_watertight for m in surfaces.items)
    image = image_to_array(depth.items[-1])
    assert image.shape == (48, 64) and np.isfinite(image).sum() > 30
    assert 0.24 < np.nanmin(image) < 0.3  # its near side, 0.3 m away less its 4 cm radius
    assert info.items[-1].k[0] == 55.0 and info.items[-1].header.frame_id == depth.items[-1].header.frame_id


def test_a_camera_moved_by_another_node_sees_from_there_and_a_bad_pose_is_refused(ros, sim_node, tmp_path):
    depth = Inbox(ros, Image, '/slime_sim/camera/depth')
    where = Inbox(ros, PoseStamped, '/slime_sim/camera/pose')
    status = Inbox(ros, String, '/slime_sim/status', LATCHED)
    poses = ros.create_publisher(PoseStamped, 'camera/pose', 10)
    sim_node(camera_file(tmp_path), 'status_every:=100')
    assert spin_until(ros, lambda: depth.items)
    further = PoseStamped()
    further.header.frame_id = 'world'
    further.pose.position.y, further.pose.position.z = -0.6, 0.04
    half = math.sqrt(0.5)  # optical +z along world +y, image down along world -z
    further.pose.orientation.w, further.pose.orientation.x = half, -half
    poses.publish(further)
    assert spin_until(ros, lambda: where.items and abs(where.items[-1].pose.position.y + 0.6) < 1e-9)
    assert spin_until(ros, lambda: 0.54 < np.nanmin(image_to_array(depth.items[-1])) < 0.6)
    bad = PoseStamped()
    bad.header.frame_id = 'world'
    bad.pose.position.x = math.nan
    bad.pose.orientation.w = 1.0
    poses.publish(bad)
    assert spin_until(ros, lambda: statuses(status, 'camera_rejected'))
    assert 'position' in statuses(status, 'camera_rejected')[0]['reason']
    elsewhere = PoseStamped()
    elsewhere.header.frame_id = 'base_link'
    elsewhere.pose.orientation.w = 1.0
    for _ in range(20):  # a stream of them: counted, ~/status told once a status period
        poses.publish(elsewhere)
        spin_until(ros, lambda: False, 0.1)  # 10 ms apart, a busy CI machine's node dropped some (queue of 5)
    assert spin_until(ros, lambda: statuses(status, 'running')[-1].get('camera_poses', {}).get('rejected') == 21)
    assert len(statuses(status, 'camera_rejected')) < 21
    assert any("frame 'base_link'" in s['reason'] for s in statuses(status, 'camera_rejected'))
    seen = len(where.items)
    assert spin_until(ros, lambda: len(where.items) > seen + 2) and where.items[-1].pose.position.y == -0.6


def test_a_camera_only_node_records_a_rerun_layout_that_shows_the_particles(ros, sim_node, tmp_path):
    from rerun.chunk import RrdReader
    proc = sim_node(camera_file(tmp_path), f'record_rrd:={tmp_path / "run.rrd"}', 'max_steps:=30')
    assert proc.wait(timeout=120) == 0
    reader = RrdReader(str(tmp_path / 'run.rrd'))
    (blueprint,) = reader.blueprints()
    names = {n for c in reader.stream(store=blueprint).collect().stream() for n in c.to_record_batch().schema.names}
    assert 'EntityBehavior:visible' not in names  # no surface drawn: the particles are not hidden
    assert '/camera/depth' in rrd_rows(tmp_path / 'run.rrd')


def test_surface_rate_is_live_and_a_node_started_without_one_refuses_it(ros, sim_node, tmp_path):
    surfaces = Inbox(ros, Marker, '/slime_sim/surface')
    proc = sim_node('surface_rate:=20.0')
    assert spin_until(ros, lambda: surfaces.items)
    assert set_parameter(ros, 'surface_rate', 0.0).successful
    spin_until(ros, lambda: False, 1.0)
    seen = len(surfaces.items)
    spin_until(ros, lambda: False, 2.0)
    assert len(surfaces.items) == seen and proc.poll() is None
    proc.terminate()
    proc.wait(timeout=60)
    sim_node()  # the small scene has no surface block: no surface, and none can be asked for later
    refused = set_parameter(ros, 'surface_rate', 10.0)
    assert not refused.successful and 'started without a surface' in refused.reason
