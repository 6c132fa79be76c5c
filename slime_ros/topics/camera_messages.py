"""The depth camera's image as ROS sees one: sensor_msgs/Image (32FC1, metres, NaN where nothing is hit) and
CameraInfo stamped in its optical frame, the camera's pose as a PoseStamped in the world frame (no tf is
published: the tf2 wheels are not available, so a consumer places the optical frame from this pose), and
optionally the visible surface as a PointCloud2 in the optical frame."""
from array import array

import numpy as np
from geometry_msgs.msg import PoseStamped
from sensor_msgs.msg import CameraInfo, Image

from slime_ros.topics.messages import cloud, stamp


def depth_image(image, t):
    msg = Image()
    msg.header.frame_id = image.frame_id
    msg.header.stamp = stamp(t)
    msg.height, msg.width = image.depth.shape
    msg.encoding = '32FC1'
    msg.is_bigendian = 0
    msg.step = 4 * msg.width
    data = array('B')
    data.frombytes(np.ascontiguousarray(image.depth, dtype='<f4').tobytes())
    msg.data = data
    return msg


def camera_info(image, t):
    """Pinhole intrinsics, no distortion (plumb_bob with zero coefficients)."""
    k = image.intrinsics
    msg = CameraInfo()
    msg.header.frame_id = image.frame_id
    msg.header.stamp = stamp(t)
    msg.height, msg.width = k.height, k.width
    msg.distortion_model = 'plumb_bob'
    msg.d = [0.0] * 5
    msg.k = [k.fx, 0.0, k.cx, 0.0, k.fy, k.cy, 0.0, 0.0, 1.0]
    msg.r = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    msg.p = [k.fx, 0.0, k.cx, 0.0, 0.0, k.fy, k.cy, 0.0, 0.0, 0.0, 1.0, 0.0]
    return msg


def camera_pose(image, frame_id, t):
    """Where the optical frame is in `frame_id` (the node's world frame)."""
    msg = PoseStamped()
    msg.header.frame_id = frame_id
    msg.header.stamp = stamp(t)
    p, q = image.position, image.orientation
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = (float(c) for c in p)
    o = msg.pose.orientation
    o.w, o.x, o.y, o.z = (float(c) for c in q)
    return msg


def visible_points(image, t):
    x, y, z = np.asarray(image.points, dtype=np.float32).reshape(-1, 3).T
    return cloud({'x': x, 'y': y, 'z': z}, image.frame_id, t)


def image_to_array(msg):
    """The depth (H, W) float32 of a 32FC1 Image (what a subscriber or a log reader does)."""
    if msg.encoding != '32FC1':
        raise ValueError(f'expected a 32FC1 depth image, got {msg.encoding!r}')
    return np.frombuffer(bytes(msg.data), dtype='<f4').reshape(msg.height, msg.width)
