"""scripts/shape_family.py: the generated keyframes have the volume asked, stand on the floor as turned, and
cover every aspect and pose; jittered starts move the bodies alike; the tables keep the promise to keyframes
within the control's bounds; and the family's hardest cases, due 0.1 s after the impact or after a first
keyframe, arrive within the promise (issue 42) from three starts each, measured on the default scene."""
import math
import os
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), 'scripts'))
import shape_family  # noqa: E402

from solver.rotation import rotation_matrix  # noqa: E402

# (shape, case, after, liveliness): the family's worst cases on time in docs/liveliness/family.csv, 0.1 s after
# the impact or the first keyframe
CASES = [('cylinder 4:1 turned', 'alone', 0.1, 0.0), ('cylinder 4:1 lying', 'alone', 0.1, 0.5),
         ('cylinder 4:1 turned', 'second', 0.1, 0.0), ('cylinder 1:4 standing', 'second', 0.1, 0.5)]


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


def test_a_jittered_start_moves_every_body_alike_by_under_half_a_spacing():
    from solver.scene import load_scene
    scene = load_scene('config/scenes/two_shapes.yaml')
    assert shape_family.jittered(scene, 0) is scene
    moved = [shape_family.jittered(scene, start) for start in (1, 2)]
    shifts = [np.subtract(m.bodies[i].center, scene.bodies[i].center) for m in moved for i in range(2)]
    assert np.array_equal(shifts[0], shifts[1]) and np.array_equal(shifts[2], shifts[3])  # the bodies alike
    assert not np.array_equal(shifts[0], shifts[2])  # each start its own
    assert all(0.0 < np.abs(d).max() <= 0.5 * scene.spacing for d in shifts)
    assert moved[0].bodies[0].radius == scene.bodies[0].radius


def test_the_worst_table_holds_the_promise_to_keyframes_the_bounds_allow_on_time():
    rows = [dict(shape='a', case='alone', after=0.1, due=0.3, liveliness=0.5, start=0, rms=0.2, late=False),
            dict(shape='b', case='alone', after=0.1, due=0.3, liveliness=0.5, start=1, rms=0.24, late=False),
            dict(shape='c', case='alone', after=0.1, due=0.3, liveliness=0.5, start=0, rms=3.0, late=True),
            dict(shape='a', case='second', after=0.2, due=0.5, liveliness=0.0, start=0, rms=0.16, late=False)]
    text = shape_family.worst_table(rows).splitlines()
    assert text[2] == '| alone | 0.1 | 0.3 | 0.5 | 0.240 | b (1) | 0.25 met | 1, 3.00 |'
    assert text[3] == '| second | 0.2 | 0.5 | 0 | 0.160 | a (0) | 0.15 MISSED | 0 |'


def test_the_tables_read_back_from_the_csv_as_written_and_show_each_aspect(tmp_path, capsys):
    import table
    rows = [dict(shape=f'{kind} 4:1 standing', case='second', after=0.1, due=0.4, liveliness=0.0, start=0, rms=rms,
                 late=late) for kind, rms, late in (('box', 2.5, True), ('cylinder', 0.14, False))]
    path = str(tmp_path / 'family.csv')
    table.write_csv([{**r, 'rms': f"{r['rms']:.4f}", 'late': 'yes' if r['late'] else ''} for r in rows], path,
                    echo=False)
    assert shape_family.read_rows(path) == rows
    text = shape_family.aspect_table(rows, 'second', 0.0).splitlines()
    assert text[0] == '| second, liveliness 0: height / width | 0.1 s after |'
    assert '| 4:1 | 0.14 (1 late) |' in text and '| 1:4 | - |' in text
    shape_family.main(['--table', path])
    assert shape_family.tables(rows) in capsys.readouterr().out


def run_from(name, case, after, dial, start, tmp_path):
    """The RMS (spacings) and lateness of one family run on the default scene."""
    from solver.scene import load_scene
    scene = load_scene('config/scenes/default.yaml')
    shape = next(s for s in shape_family.family(0.01) if s.name == name)
    kfs = shape_family.keyframes(shape, shape_family.write(shape, str(tmp_path)), case, after,
                                 shape_family.first_of_two(0.01, str(tmp_path)))
    return shape_family.run(scene, kfs, dial, start, shape_family.Sampler())


@pytest.mark.slow
@pytest.mark.parametrize('start', [0, 1, 2])
@pytest.mark.parametrize('name, case, after, dial', CASES)
def test_the_familys_hard_cases_arrive_within_the_promise_from_jittered_starts(tmp_path, name, case, after, dial,
                                                                              start):
    """On the default scene (the 10k ball dropped, landed by 0.2 s), the worst of docs/liveliness/family.csv's
    cases, each from the scene's start and two jittered ones: within 0.25 spacings at the default dial, 0.15 at
    0, on time (the control announces none of them late)."""
    rms, late = run_from(name, case, after, dial, start, tmp_path)
    assert not late and rms < shape_family.PROMISE[dial], (rms, late)


@pytest.mark.slow
def test_a_column_the_bounds_cannot_raise_in_time_is_announced_late_before_its_time(tmp_path):
    """The 60 cm column 0.1 s after a block: its top must rise 0.4 m, 0.16 s at control.max_speed and
    max_acceleration; the control says so, and the family's promise leaves it out."""
    rms, late = run_from('cylinder 4:1 standing', 'second', 0.1, 0.5, 0, tmp_path)
    assert late and rms > 1.0, (rms, late)


def test_a_keyframe_whose_turn_comes_late_counts_late_at_the_first_step_toward_it(tmp_path):
    """The first keyframe half a metre off, due at once: steered past its time, so the second's turn comes after
    its own; the run goes on to it and says so."""
    from simhelpers import demanding_scene

    from solver.scene import scene_from_dict
    scene = scene_from_dict(demanding_scene([], steps=20), source='<test>', base_dir='config/scenes')
    shape = shape_family.family(scene.bodies[0].radius ** 3 * 4.0 / 3.0 * math.pi, aspects=(1.0,),
                                poses=('standing',))[0]
    path = shape_family.write(shape, str(tmp_path))
    far = shape_family.keyframe(shape, path, 0.05, at=(0.45, 0.45), kf_id='far')
    rms, late = shape_family.run(scene, [far, shape_family.keyframe(shape, path, 0.1, kf_id='second')], 0.0, 0,
                                 shape_family.Sampler())
    assert late and rms > 1.0, (rms, late)


def test_measure_runs_each_shape_case_time_and_dial_and_its_worst_again_from_jittered_starts(tmp_path):
    from simhelpers import demanding_scene

    from solver.scene import scene_from_dict
    scene = scene_from_dict(demanding_scene([], steps=20), source='<test>', base_dir='config/scenes')
    shapes = shape_family.family(scene.bodies[0].radius ** 3 * 4.0 / 3.0 * math.pi, aspects=(2.0,),
                                 poses=('standing',))
    rows = shape_family.measure(scene, shapes, ['alone', 'second'], [0.1], [0.0, 0.5], str(tmp_path), starts=2,
                                worst=1)
    first = [(r['shape'], r['case'], r['liveliness'], r['start']) for r in rows if r['start'] == 0]
    assert first == [(s, case, dial, 0) for case in ('alone', 'second') for dial in (0.0, 0.5)
                     for s in ('box 2:1 standing', 'cylinder 2:1 standing')]
    again = [r for r in rows if r['start'] == 1]
    for r in again:  # the worst on time of its cell, again
        cell = [o for o in rows if o['start'] == 0 and (o['case'], o['liveliness']) == (r['case'], r['liveliness'])]
        assert r['shape'] == max((o for o in cell if not o['late']), key=lambda o: o['rms'])['shape']
    assert len(again) == 4 - sum(all(o['late'] for o in rows if (o['case'], o['liveliness']) == cell)
                                 for cell in {(r['case'], r['liveliness']) for r in rows})
    assert {r['due'] for r in rows if r['case'] == 'alone'} == {0.3}
    assert {r['due'] for r in rows if r['case'] == 'second'} == {shape_family.FIRST[1] + 0.1}
    assert all(0.0 <= r['rms'] < 50.0 for r in rows)
