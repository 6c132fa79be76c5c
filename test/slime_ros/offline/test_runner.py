"""slime-sim, the offline runner: outputs, summary, exit codes."""
import json
import os
import subprocess
import sys

import numpy as np
import pytest
import yaml

from slime_ros.offline import runner

SMALL = {
    'name': 'small', 'spacing': 0.01, 'alpha': 0.5,
    'bodies': [{'shape': 'sphere', 'center': [0, 0, 0.06], 'radius': 0.03}],
    'time': {'dt': 0.002, 'steps': 30},
    'effects': {'gravity': {}, 'sph': {}, 'shape_matching': {},
                'boundary': {'box': {'min': [-0.2, -0.2, 0], 'max': [0.2, 0.2, 0.3]}}},
}


def write_scene(tmp_path, data, name='scene.yaml'):
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return str(path)


def test_run_writes_trajectory_and_summary(tmp_path, capsys):
    out = tmp_path / 'out'
    code = runner.main([write_scene(tmp_path, SMALL), '--out', str(out), '--save-every', '10', '--no-progress'])
    assert code == 0
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['steps'] == 30 and summary['unstable'] is None and summary['steps_redone'] == 0
    assert summary['simulated_seconds'] == 30 * 0.002
    assert summary['particles'] > 100 and summary['effects'] == ['gravity', 'sph', 'shape_matching', 'boundary']
    assert summary['max_speed'] > 0.1  # it fell
    traj = np.load(out / 'trajectory.npz')
    assert traj['steps'].tolist() == [0, 10, 20, 30]
    assert traj['positions'].shape == (4, summary['particles'], 3)
    assert traj['positions'][-1][:, 2].mean() < traj['positions'][0][:, 2].mean()
    printed = capsys.readouterr().out
    assert 'trajectory:' in printed and 'simulated s per wall s' in printed


def test_a_scenes_spawns_change_the_bodies_on_schedule_in_the_trajectory_and_the_log(tmp_path):
    """A box added at step 10 and the ball removed at step 20: the trajectory pads to the largest count and says
    each frame's, the log's clouds change width at those steps, the estimate counts the box."""
    from slime_ros.logs import mcap_log
    box = {'shape': 'box', 'center': [0.1, 0.0, 0.1], 'size': [0.04, 0.04, 0.04]}
    data = {**SMALL, 'spawns': [{'time': 0.02, 'body': box}, {'time': 0.04, 'remove': 0}]}
    out = tmp_path / 'out'
    assert runner.main([write_scene(tmp_path, data), '--out', str(out), '--save-every', '5', '--no-progress',
                        '--mcap', str(out / 'run.mcap')]) == 0
    traj = np.load(out / 'trajectory.npz')
    ball = traj['counts'][0]
    assert traj['counts'].tolist() == [ball] * 3 + [ball + 64] * 2 + [64] * 2
    assert np.isnan(traj['positions'][0, ball:]).all() and np.isfinite(traj['positions'][3]).all()
    widths = [mcap_log.decode(s, m).width for _, s, m in mcap_log.messages(str(out / 'run.mcap'), ['/points'])]
    assert widths == [ball] * 10 + [ball + 64] * 10 + [64] * 10
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['particles'] == 64 and summary['estimate']['particles'] == ball + 64


def test_a_spawn_outside_the_walls_stops_the_run_there_with_the_reason_and_exit_1(tmp_path, capsys):
    data = {**SMALL, 'spawns': [{'time': 0.01, 'body': {'shape': 'sphere', 'center': [0.0, 0.0, 0.29],
                                                         'radius': 0.03}}]}
    out = tmp_path / 'out'
    assert runner.main([write_scene(tmp_path, data), '--out', str(out), '--no-progress']) == 1
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['steps'] == 5 and 'outside the walls' in summary['spawn_failed']  # at the start of step 6
    assert 'a spawn of the scene failed after step 5' in capsys.readouterr().err


def test_steps_option_and_summary_json_path(tmp_path):
    target = tmp_path / 'elsewhere' / 's.json'
    code = runner.main([write_scene(tmp_path, SMALL), '--steps', '5', '--out', str(tmp_path / 'o'),
                        '--summary-json', str(target), '--no-progress'])
    assert code == 0
    assert json.loads(target.read_text())['steps'] == 5


def test_bad_scene_exits_2_with_the_reason(tmp_path, capsys):
    bad = dict(SMALL, spacng=0.01)
    assert runner.main([write_scene(tmp_path, bad), '--no-progress']) == 2
    assert 'spacng: unknown key' in capsys.readouterr().err


def test_the_quality_option_replaces_the_scenes_preset_and_the_summary_names_it(tmp_path):
    """--quality accurate on a scene at quality fast: the explicit integrator at the scene's own spacing (fast's
    coarser sampling gone: fewer particles at fast)."""
    scene = write_scene(tmp_path, dict(SMALL, quality='fast', time={'steps': 4, 'dt': 0.002}))
    counts = {}
    for option in ([], ['--quality', 'accurate']):
        out = tmp_path / ('o' + ''.join(option))
        assert runner.main([scene, '--out', str(out), '--no-progress', *option]) == 0
        summary = json.loads((out / 'summary.json').read_text())
        counts[summary['quality']] = summary['particles']
        assert summary['integrator'] == ('explicit' if option else 'sweeps')
    assert set(counts) == {'fast', 'accurate'} and counts['fast'] < 0.7 * counts['accurate']
    with pytest.raises(SystemExit):
        runner.main([scene, '--quality', 'best'])  # argparse: names the choices


def test_a_failed_health_check_stops_the_run_and_exits_1_with_the_report(tmp_path, capsys, monkeypatch):
    class BlowsUpAtStep7(runner.Simulation):
        def _substeps(self, refine):
            super()._substeps(refine)
            if self.state.step == 7:
                self.state.v[3, 0] = np.nan

    monkeypatch.setattr(runner, 'Simulation', BlowsUpAtStep7)
    code = runner.main([write_scene(tmp_path, SMALL), '--out', str(tmp_path / 'w'), '--no-progress'])
    assert code == 1
    assert 'unstable at step 7: 1 particle(s) non-finite' in capsys.readouterr().err
    summary = json.loads((tmp_path / 'w' / 'summary.json').read_text())
    report = summary['unstable']
    assert report['step'] == 7 and report['check'] == 'non-finite' and report['count'] == 1
    assert summary['steps'] == 6  # completed; the report names the step that failed


def test_keyframe_scene_reports_the_rms_at_each_keyframe(tmp_path, capsys):
    data = dict(SMALL, keyframes=[{'id': 'star', 'mesh': os.path.abspath('config/meshes/star.stl'), 'step': 20,
                                   'fit_volume': True, 'position': [0, 0, 0.03]}])
    assert runner.main([write_scene(tmp_path, data), '--out', str(tmp_path / 'k'), '--no-progress']) == 0
    summary = json.loads((tmp_path / 'k' / 'summary.json').read_text())
    hit = summary['keyframes']['reached'][0]
    assert hit['keyframe'] == 'star' and hit['step'] == 20 and hit['rms_spacings'] > 0
    # a correlation: near 0 (or a little under) when, as here (a ball made a star in 40 ms), the control overrides
    assert -1.0 <= summary['keyframes']['character_kept'] <= 1.0
    assert summary['keyframes']['sampling']['star']['watertight'] is True
    assert "keyframe 'star' at step 20 (0.040 s): RMS" in capsys.readouterr().out


def test_console_script_is_installed_and_runs(tmp_path):
    script = os.path.join(os.path.dirname(sys.executable), 'slime-sim')
    assert os.access(script, os.X_OK), 'make test installs the package; slime-sim should be on the venv PATH'
    out = subprocess.run([script, write_scene(tmp_path, SMALL), '--steps', '3', '--out', str(tmp_path / 'c'),
                          '--no-progress'], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert '3 steps' in out.stdout


def test_mcap_recording_reads_back_with_rosbags_and_the_mcap_ros2_decoder(tmp_path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.highlevel import AnyReader

    bag = tmp_path / 'run.mcap'
    out = tmp_path / 'o'
    assert runner.main([write_scene(tmp_path, SMALL), '--steps', '12', '--out', str(out), '--save-every', '1',
                        '--mcap', str(bag), '--no-progress']) == 0
    traj = np.load(out / 'trajectory.npz')
    with open(bag, 'rb') as f:  # decoder 1: mcap_ros2 with the schema text in the file
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == 'ros2'
        clouds = [(m.log_time, d) for _, _, m, d in reader.iter_decoded_messages(topics=['/points'])]
    assert [t for t, _ in clouds] == [round(k * 0.002 * 1e9) for k in range(1, 13)]
    for k, (_, cloud) in enumerate(clouds, start=1):
        xyz = np.frombuffer(bytes(cloud.data), dtype=np.float32).reshape(-1, cloud.point_step // 4)[:, :3]
        assert np.array_equal(xyz, traj['positions'][k])
    from pathlib import Path
    with AnyReader([Path(bag)]) as reader:  # decoder 2: rosbags, no metadata.yaml
        counts = {c.topic: c.msgcount for c in reader.connections}
        assert counts == {'/points': 12, '/clock': 12, '/slime_sim/kinetic_energy': 12}  # no keyframe: no rms
        stamps = [reader.deserialize(raw, con.msgtype).clock.nanosec
                  for con, _, raw in reader.messages([c for c in reader.connections if c.topic == '/clock'])]
        assert stamps == sorted(stamps) and stamps[-1] == 24_000_000


def test_rollback_redoes_failing_steps_with_more_substeps_and_the_summary_says_so(tmp_path):
    stiff = dict(SMALL, time={'dt': 0.004, 'steps': 150}, guard={'on_failure': 'rollback'},
                 effects=dict(SMALL['effects'], sph={'sound_speed': 30.0}))
    assert runner.main([write_scene(tmp_path, dict(stiff, guard={'on_failure': 'stop'})), '--out',
                        str(tmp_path / 'a'), '--no-progress']) == 1
    assert runner.main([write_scene(tmp_path, stiff), '--out', str(tmp_path / 'b'), '--no-progress']) == 0
    summary = json.loads((tmp_path / 'b' / 'summary.json').read_text())
    assert summary['unstable'] is None and summary['steps_redone'] > 0 and summary['substeps']['max'] >= 2


def test_a_run_of_two_materials_draws_its_points_by_material_in_rerun(tmp_path):
    """The fluid poured onto the elastic block (its fluid spawned): rerun's slime/materials gives the block's
    points the label of `elastic` and the poured ones `fluid`, from the first step the fluid is in."""
    from simhelpers import rrd_rows
    out = tmp_path / 'o'
    assert runner.main(['config/scenes/pour_on_block.yaml', '--out', str(out), '--steps', '8', '--no-progress',
                        '--rrd', str(tmp_path / 'run.rrd')]) == 0
    rows = rrd_rows(tmp_path / 'run.rrd')['/slime/materials']
    context = [b for b in rows if any('AnnotationContext' in n for n in b.schema.names)]
    assert len(context) == 1 and all(name in str(context[0]) for name in ('scene', 'fluid', 'elastic'))
    ids = [set(v) for b in rows if 'Points3D:class_ids' in b.schema.names
           for v in b.column('Points3D:class_ids').to_pylist() if v]
    assert len(ids) == 8 and ids[-1] == {1, 2}  # names: scene 0, fluid 1, elastic 2
