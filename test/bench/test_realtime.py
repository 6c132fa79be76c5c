"""bench_realtime's arithmetic: the real-time particle count between two measured sizes, and the gaps."""
import math
import os
import sys

import pytest

sys.path.insert(0, os.path.join(os.path.dirname(__file__), '..', '..', 'bench'))
import bench_realtime  # noqa: E402


def test_the_count_at_one_is_interpolated_on_the_log_log_line():
    rows = [{'particles': n, 'simulated_s_per_wall_s': 4000.0 / n} for n in (1000, 2000, 8000)]  # rate ~ 1 / n
    assert bench_realtime.largest_real_time(rows) == 4000
    assert bench_realtime.largest_real_time([{'particles': 1000, 'simulated_s_per_wall_s': 0.5}]) is None
    assert bench_realtime.largest_real_time([{'particles': 1000, 'simulated_s_per_wall_s': 2.0}]) == 1000


def test_gaps_are_the_longest_in_ms_and_in_median_gaps():
    got = bench_realtime.gaps([0.0, 0.1, 0.2, 0.5, 0.6])
    assert got['longest_gap_ms'] == pytest.approx(300.0)
    assert got['longest_gap_in_median_gaps'] == pytest.approx(3.0)
    assert math.isnan(bench_realtime.gaps([0.0])['longest_gap_ms'])


def test_the_scene_files_are_each_integrators_default_scene_with_absolute_meshes(tmp_path):
    from bench_step import SCENES
    from solver.scene import load_scene
    for name, source in SCENES.items():
        written, own = load_scene(bench_realtime.scene_file(name, str(tmp_path))), load_scene(source)
        assert (written.time, written.effects, written.control) == (own.time, own.effects, own.control)
        assert written.time.integrator == name
        assert os.path.isabs(written.keyframes[0].mesh) and os.path.samefile(written.keyframes[0].mesh,
                                                                             own.keyframes[0].mesh)


def test_the_explicit_reference_is_the_default_slime_stepped_and_steered_for_short_substeps():
    from dataclasses import replace

    from bench_step import SCENES
    from solver.scene import load_scene
    default, reference = load_scene(SCENES['sweeps']), load_scene(SCENES['explicit'])
    assert (default.time.integrator, default.time.substeps, default.time.adaptive.sound) == ('sweeps', 2, None)
    assert reference.time.integrator == 'explicit' and reference.time.adaptive.sound is not None
    same = ('time', 'control', 'quality', 'name', 'source')  # the stepping (its preset), the control, the labels
    assert replace(default, **{k: getattr(reference, k) for k in same}) == reference  # the same slime and keyframe
