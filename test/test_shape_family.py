"""scripts/shape_family.py: the generated keyframes have the volume asked, stand on the floor as turned, and
cover every aspect and pose; and the dial fitted to the work left brings the family's tall shapes, due soon
after the impact, within the default's promise (issue 42), measured on the default scene."""
import math
import os
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), 'scripts'))
import shape_family  # noqa: E402

from solver.rotation import rotation_matrix  # noqa: E402


def test_every_shape_has_the_volume_asked_and_rests_on_the_floor_as_turned():
    shapes = shape_family.family(0.01)
    assert len(shapes) == 2 * 3 * len(shape_family.ASPECTS) - 1  # the cube lying is the cube standing
    assert len({s.name for s in shapes}) == len(shapes)
    for shape in shapes:
        assert shape.mesh.is_watertight and shape.mesh.volume == pytest.approx(0.01, rel=1e-9), shape.name
        turned = shape.mesh.vertices @ rotation_matrix(shape.orientation).T
        assert (turned[:, 2] + shape.rest_height()).min() == pytest.approx(0.0, abs=1e-12)
        extent = np.ptp(shape.mesh.vertices, axis=0)
        assert extent[2] / extent[0] == pytest.approx(shape.aspect, rel=1e-6), shape.name  # height over width
    lying = next(s for s in shapes if s.name == 'cylinder 4:1 lying')
    standing = next(s for s in shapes if s.name == 'cylinder 4:1 standing')
    assert lying.rest_height() < standing.rest_height() / 3.0  # laid down, a column is low
    axis = rotation_matrix(shape_family.TURNED) @ [0.0, 0.0, 1.0]
    assert axis == pytest.approx([math.sqrt(0.5), math.sqrt(0.5), 0.0], abs=1e-12)  # lying, 45 degrees round


def test_a_keyframe_puts_the_shape_on_the_floor_at_its_time(tmp_path):
    shape = shape_family.family(0.01, aspects=(2.0,), poses=('lying',))[1]
    path = shape_family.write(shape, str(tmp_path))
    kf = shape_family.keyframe(shape, path, 0.45, at=(0.1, -0.2))
    assert os.path.isfile(path) and kf.time == 0.45 and kf.orientation == shape.orientation
    assert kf.position == pytest.approx((0.1, -0.2, shape.rest_height()))


@pytest.mark.slow
@pytest.mark.parametrize('name, due', [('cylinder 4:1 standing', 0.45), ('box 4:1 standing', 0.35),
                                       ('cylinder 1:4 lying', 0.35)])
def test_a_tall_shape_due_soon_after_the_impact_arrives_within_the_defaults_promise(tmp_path, name, due):
    """On the default scene (the 10k ball dropped, landing about 0.2 s): the issue's column, 60 cm tall, due 0.45
    s arrived 1.2 spacings off at the default dial (0.13 exact); these three shapes, 1.2-1.6 off before the
    easing was fitted to the work left, now arrive within 0.25 (0.13-0.17 measured)."""
    from dataclasses import replace

    from solver.scene import load_scene
    from solver.simulation import Simulation
    scene = load_scene('config/scenes/default.yaml')
    shape = next(s for s in shape_family.family(0.01) if s.name == name)
    kf = shape_family.keyframe(shape, shape_family.write(shape, str(tmp_path)), due)
    sim = Simulation(replace(scene, keyframes=[kf]))
    assert sim.control_settings(['liveliness'])['liveliness'] == 0.5
    for _ in range(kf.target_step(sim.dt)):
        frame = sim.step()
    hit, = [e for e in frame.events if e.kind == 'keyframe_reached']
    assert hit.rms_spacings < 0.25, hit


def test_measure_runs_each_shape_at_each_time_and_dial(tmp_path):
    from simhelpers import demanding_scene

    from solver.scene import scene_from_dict
    scene = scene_from_dict(demanding_scene([], steps=20), source='<test>', base_dir='config/scenes')
    shapes = shape_family.family(scene.bodies[0].radius ** 3 * 4.0 / 3.0 * math.pi, aspects=(2.0,),
                                 poses=('standing',))
    rows = shape_family.measure(scene, shapes, [0.2], [0.0, 0.5], str(tmp_path))
    assert [(r['shape'], r['due'], r['liveliness']) for r in rows] == [
        ('box 2:1 standing', 0.2, 0.0), ('box 2:1 standing', 0.2, 0.5),
        ('cylinder 2:1 standing', 0.2, 0.0), ('cylinder 2:1 standing', 0.2, 0.5)]
    assert all(0.0 <= r['rms'] < 5.0 for r in rows)
