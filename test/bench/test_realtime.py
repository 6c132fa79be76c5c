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


def test_the_scene_files_step_the_default_scene_by_each_integrator(tmp_path):
    from solver.scene import load_scene
    explicit = load_scene(bench_realtime.scene_file('explicit', str(tmp_path)))
    sweeps = load_scene(bench_realtime.scene_file('sweeps', str(tmp_path)))
    default = load_scene(bench_realtime.DEFAULT)
    assert explicit.time == default.time  # the default scene's own stepping
    assert (sweeps.time.integrator, sweeps.time.substeps, sweeps.time.adaptive) == ('sweeps', 2, None)
    assert sweeps.time.dt == default.time.dt and sweeps.effects == default.effects
    assert os.path.samefile(sweeps.keyframes[0].mesh, default.keyframes[0].mesh)
