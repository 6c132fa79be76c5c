"""A run with colliders, offline: slime-sim's summary, its MCAP log (markers and wrenches as the node
publishes them, decoded by the official reader), its rerun file (shapes moved each step, the force plotted),
and the log converted to rerun drawing the same."""
import json

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from simhelpers import rerun_verify, rrd_rows
from slime_ros.logs import mcap_log
from slime_ros.offline import runner

LYING = [0.7071068, 0.7071068, 0.0, 0.0]  # the capsule's axis along y
SCENE = {
    'name': 'pushed', 'spacing': 0.01, 'alpha': 0.2,
    'bodies': [{'shape': 'sphere', 'center': [0.0, 0.0, 0.04], 'radius': 0.04}],
    'time': {'dt': 1 / 60, 'integrator': 'sweeps', 'substeps': 2,
             'adaptive': {'cfl': 1.0, 'force': None, 'sound': None}},
    'effects': {'gravity': {}, 'sph': {}, 'shape_matching': {'lag_time': 0.1},  # no walls: the ground holds it
                'colliders': {'shapes': [
                    {'name': 'pusher', 'shape': 'capsule', 'radius': 0.02, 'length': 0.06,
                     'path': [{'time': 0.0, 'position': [-0.15, 0.0, 0.03], 'orientation': LYING},
                              {'time': 0.5, 'position': [0.15, 0.0, 0.03], 'orientation': LYING}]},
                    {'name': 'ground', 'shape': 'plane', 'friction': 0.4}]}},
}
STEPS = 30


@pytest.fixture(scope='module')
def run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp('colliders')
    (tmp / 'pushed.yaml').write_text(yaml.safe_dump(SCENE))
    assert runner.main([str(tmp / 'pushed.yaml'), '--steps', str(STEPS), '--out', str(tmp / 'o'), '--no-progress',
                        '--mcap', str(tmp / 'run.mcap'), '--rrd', str(tmp / 'run.rrd')]) == 0
    return tmp


def decoded(path):
    with open(path, 'rb') as f:
        return [(c.topic, d) for _, c, _, d in make_reader(f, decoder_factories=[DecoderFactory()])
                .iter_decoded_messages()]


def test_the_summary_has_each_colliders_peak_force_and_penetration(run):
    summary = json.loads((run / 'o' / 'summary.json').read_text())
    pusher = summary['colliders']['pusher']
    assert pusher['peak_force_n'] > 0.0 and pusher['max_penetration_spacings'] < 0.1
    assert set(summary['colliders']) == {'pusher', 'ground'}


def test_the_log_holds_the_markers_and_wrenches_the_node_would_publish(run):
    messages = decoded(run / 'run.mcap')
    arrays = [d for t, d in messages if t == '/slime_sim/colliders']
    assert len(arrays) == STEPS
    parts = [(m.ns, m.id, m.type) for m in arrays[0].markers]
    assert parts == [('pusher', 0, 3), ('pusher', 1, 2), ('pusher', 2, 2), ('ground', 0, 1)]  # cylinder, 2 spheres
    xs = [a.markers[0].pose.position.x for a in arrays]
    assert np.allclose(np.diff(xs), 0.3 / 0.5 / 60)  # the path's 0.6 m/s
    pushed = [d.wrench.force.x for t, d in messages if t == '/slime_sim/colliders/pusher/wrench']
    assert len(pushed) == STEPS and min(pushed) < -0.01 and max(pushed) <= 1e-9  # resisted along -x, never pulled
    weight = [d.wrench.force.z for t, d in messages if t == '/slime_sim/colliders/ground/wrench']
    assert min(weight[-5:]) < 0.0  # pressed down by the ball resting on it


def test_the_rerun_file_verifies_and_moves_the_shapes_each_step(run, tmp_path):
    passed, printed = rerun_verify(run / 'run.rrd', tmp_path)
    assert passed, printed
    rows = rrd_rows(run / 'run.rrd')
    assert {'/colliders/pusher/0', '/colliders/pusher/1', '/colliders/ground/0', '/wrench/pusher/force'} <= set(rows)
    moved = [x for b in rows['/colliders/pusher/0'] if 'Transform3D:translation' in b.schema.names
             for x in b.column('Transform3D:translation').to_pylist() if x]
    assert len(moved) == STEPS


def test_the_log_converts_to_the_same_collider_entities(run, tmp_path):
    out = tmp_path / 'converted.rrd'
    mcap_log.to_rerun(str(run / 'run.mcap'), str(out))
    live, converted = rrd_rows(run / 'run.rrd'), rrd_rows(out)
    assert {p for p in live if p.startswith(('/colliders', '/wrench'))} == \
        {p for p in converted if p.startswith(('/colliders', '/wrench'))}
