"""slime-batch: specs are checked before anything runs, jobs run on Dask (a local cluster, and a real
scheduler with two workers, one of them killed mid-run), outputs are atomic and a second run resumes."""
import csv
import json
import os
import signal
import subprocess
import sys
import time

import pytest
import yaml

from slime_ros.batch.job import jitter_start, read, record_failure, run_job
from slime_ros.batch.spec import Job, SpecError, apply, load_spec, parse_path
from slime_ros.offline import runner
from solver.scene import scene_from_dict
from solver.simulation import Simulation

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))
DROP = os.path.join(ROOT, 'config/scenes/drop.yaml')
BIN = os.path.dirname(sys.executable)


def spec(tmp_path, name='spec.yaml', **data):
    path = tmp_path / name
    path.write_text(yaml.safe_dump({'base': DROP, 'steps': 8, **data}))
    return str(path)


def direct(job):
    """The job run straight through the offline runner, as a reference result."""
    sim = Simulation(scene_from_dict(job.data, source=job.source, base_dir=job.base_dir))
    jitter_start(sim, job.seed, 0.05)
    summary, _, saved = runner.run(sim, job.steps, 10, progress=False, tune_threads=False, threads=1)
    return summary, saved[-1]


def test_dotted_paths():
    assert parse_path('effects.sph.sound_speed') == ['effects', 'sph', 'sound_speed']
    assert parse_path('bodies[0].center') == ['bodies', 0, 'center']
    data = {'bodies': [{'radius': 1.0}]}
    apply(data, 'bodies[0].radius', 2.0)
    apply(data, 'effects.sph.sound_speed', 4.0)
    assert data == {'bodies': [{'radius': 2.0}], 'effects': {'sph': {'sound_speed': 4.0}}}
    with pytest.raises(SpecError, match=r'no item \[3\]'):
        apply(data, 'bodies[3].radius', 1.0)
    with pytest.raises(SpecError, match='not a dotted scene key'):
        parse_path('bodies..radius')


def test_grid_times_seeds_with_stable_ids(tmp_path):
    jobs, options = load_spec(spec(tmp_path, grid={'bodies[0].radius': [0.03, 0.04], 'alpha': [0.2, 0.5]},
                                   jobs=[{'alpha': 0.9}], seeds=[0, 1]))
    assert len(jobs) == (4 + 1) * 2 and len({j.id for j in jobs}) == 10
    assert {tuple(sorted(j.settings.items())) for j in jobs} >= {(('alpha', 0.9),)}
    again, _ = load_spec(spec(tmp_path, name='again.yaml', grid={'bodies[0].radius': [0.03, 0.04],
                                                                  'alpha': [0.2, 0.5]},
                              jobs=[{'alpha': 0.9}], seeds=[0, 1]))
    assert [j.id for j in again] == [j.id for j in jobs]  # same setting, same directory: resumable
    assert options == {'mcap': False, 'rrd': False, 'jitter': 0.05, 'surface': None}


@pytest.mark.parametrize('data, message', [
    ({'grid': {'effects.sph.nope': [1.0]}}, r'effects.sph.nope: unknown key; valid keys here: kernel_radius'),
    ({'grid': {'alpha': []}}, r'grid: alpha: an axis needs a non-empty list'),
    ({'grid': {'alpha': [0.2, 2.0]}}, r'alpha'),
    ({'jobs': [{'keyframes': [{'mesh': 'missing.stl', 'time': 0.1}]}]}, r'missing.stl.* does not exist'),
    ({'grdi': {'alpha': [0.2]}}, r'unknown key\(s\) grdi; valid: base'),
    ({'seeds': []}, r'seeds: a non-empty list'),
    ({'base': 'nowhere.yaml'}, r"base: 'nowhere.yaml' does not exist"),
    ({'record': {'surface': 'obj'}}, r'record.surface: npz or ply'),
    ({'jobs': [{'camera': {'position': [0, 0, 1], 'look_at': [0, 0, 1]}}]}, r'camera: target .* is the camera position'),
])
def test_a_bad_spec_is_refused_before_anything_runs(tmp_path, data, message):
    path = spec(tmp_path, **data)
    with pytest.raises(SpecError, match=message):
        load_spec(path)
    out = subprocess.run([os.path.join(BIN, 'slime-batch'), path, '--out', str(tmp_path / 'out')],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 2 and 'slime-batch:' in out.stderr
    assert not (tmp_path / 'out').exists()  # nothing ran


def test_local_workers_get_one_numba_thread_and_this_process_keeps_its_environment():
    """Setting NUMBA_NUM_THREADS in the calling process broke every later numba compile in it (found by CI)."""
    from slime_ros.batch.cli import client_for
    before = dict(os.environ)
    client, cluster = client_for(None, 2)
    try:
        # builtins only: the workers cannot import this test module
        assert set(client.run(eval, "__import__('os').environ.get('NUMBA_NUM_THREADS')").values()) == {'1'}
        assert set(client.run(eval, "__import__('numba').config.NUMBA_NUM_THREADS").values()) == {1}
    finally:
        client.close()
        cluster.close()
    threads = ('NUMBA_NUM_THREADS', 'OMP_NUM_THREADS', 'MKL_NUM_THREADS', 'OPENBLAS_NUM_THREADS')
    assert {k: os.environ.get(k) for k in threads} == {k: before.get(k) for k in threads}


def read_table(out):
    with open(os.path.join(out, 'table.csv'), encoding='utf-8') as f:
        return list(csv.DictReader(f))


def test_local_cluster_runs_every_job_and_a_second_run_skips_them(tmp_path):
    path = spec(tmp_path, grid={'bodies[0].radius': [0.03, 0.04]}, seeds=[0, 2])
    out = str(tmp_path / 'out')
    cmd = [os.path.join(BIN, 'slime-batch'), path, '--out', out, '--workers', '2', '--no-progress']
    first = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert first.returncode == 0, first.stderr
    jobs, _ = load_spec(path)
    rows = {r['job']: r for r in read_table(out)}
    assert set(rows) == {j.id for j in jobs} and all(r['status'] == 'ok' for r in rows.values())
    for job in jobs:  # the right result: what the offline runner gives for the same scene and seed
        summary, _ = direct(job)
        assert float(rows[job.id]['final_kinetic_energy']) == pytest.approx(summary['final_kinetic_energy'],
                                                                             rel=1e-12)
    assert rows[jobs[0].id]['final_kinetic_energy'] != rows[jobs[1].id]['final_kinetic_energy']  # the seed acts
    stamps = {j.id: os.stat(os.path.join(out, j.id, 'summary.json')).st_mtime_ns for j in jobs}
    second = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert second.returncode == 0, second.stderr
    assert {j.id: os.stat(os.path.join(out, j.id, 'summary.json')).st_mtime_ns for j in jobs} == stamps
    assert len(read_table(out)) == len(jobs)


def test_a_failed_job_is_recorded_atomically_and_retried(tmp_path):
    jobs, options = load_spec(spec(tmp_path))
    good = jobs[0]
    broken = Job('broken', {'x': 1}, 0, 5, {**good.data, 'bodies': 'not a list'}, good.base_dir, 'test')
    record = run_job(broken, str(tmp_path), options)
    assert record['status'] == 'failed' and 'bodies' in record['error'] and 'Traceback' in record['traceback']
    assert os.listdir(tmp_path / 'broken') == ['error.json']
    assert not [n for n in os.listdir(tmp_path) if n.startswith('.')]  # no temporary left behind
    fixed = Job('broken', {'x': 1}, 0, 5, good.data, good.base_dir, 'test')
    assert run_job(fixed, str(tmp_path), options)['status'] == 'ok'  # a failure is run again
    assert sorted(os.listdir(tmp_path / 'broken')) == ['summary.json', 'trajectory.npz']


def test_a_job_records_its_surfaces_for_a_data_set(tmp_path):
    from slime_ros.offline.surface_files import read_surfaces
    jobs, options = load_spec(spec(tmp_path, record={'surface': 'npz'}))
    os.makedirs(tmp_path / 'out')
    record = run_job(jobs[0], str(tmp_path / 'out'), options)
    assert record['status'] == 'ok' and record['surfaces'] == {'npz': 'surfaces.npz', 'count': 1}
    (step, _, vertices, faces), = read_surfaces(tmp_path / 'out' / jobs[0].id / 'surfaces.npz')
    assert step == 1 and len(faces) > 100 and vertices.shape[1] == 3  # 8 steps of 2 ms at 10 per s: one


def test_a_job_whose_task_was_lost_is_recorded_like_a_failure(tmp_path):
    jobs, _ = load_spec(spec(tmp_path))
    record = record_failure(str(tmp_path), jobs[0], RuntimeError('worker died 3 times'))
    assert record['status'] == 'failed' and record['error'] == 'RuntimeError: worker died 3 times'
    assert 'RuntimeError: worker died 3 times' in record['traceback']
    assert read(str(tmp_path), jobs[0].id) == record
    assert not [n for n in os.listdir(tmp_path) if n.startswith('.')]


def wait_for(predicate, seconds):
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(0.1)
    return False


@pytest.mark.slow
def test_a_real_scheduler_with_a_killed_worker_still_finishes_every_job_once(tmp_path):
    """`dask scheduler` and two `dask worker` processes; one worker is killed (SIGKILL) while jobs run."""
    path = spec(tmp_path, steps=500, grid={'bodies[0].radius': [0.03, 0.035, 0.04]}, seeds=[0, 1])
    jobs, _ = load_spec(path)
    out = str(tmp_path / 'out')
    env = {**os.environ, 'NUMBA_NUM_THREADS': '1'}
    sched_file = str(tmp_path / 'scheduler.json')
    procs = [subprocess.Popen([os.path.join(BIN, 'dask'), 'scheduler', '--scheduler-file', sched_file, '--port', '0',
                               '--no-dashboard'], env=env, cwd=ROOT, stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL, start_new_session=True)]
    try:
        assert wait_for(lambda: os.path.exists(sched_file), 60)
        for _ in range(2):
            procs.append(subprocess.Popen([os.path.join(BIN, 'dask'), 'worker', '--scheduler-file', sched_file,
                                           '--nthreads', '1', '--no-nanny', '--no-dashboard'], env=env, cwd=ROOT,
                                          stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                          start_new_session=True))
        address = json.load(open(sched_file))['address']
        batch = subprocess.Popen([os.path.join(BIN, 'slime-batch'), path, '--out', out, '--scheduler', address,
                                  '--no-progress'], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                 text=True)
        done = lambda: [j for j in jobs if os.path.isfile(os.path.join(out, j.id, 'summary.json'))]  # noqa: E731
        running = lambda: [n for n in os.listdir(out) if n.startswith('.')] if os.path.isdir(out) else []  # noqa: E731
        # both workers inside a job (each has its temporary directory) after at least one job finished
        assert wait_for(lambda: len(done()) >= 1 and len(running()) == 2, 300), \
            batch.stderr.read() if batch.poll() is not None else ''
        os.killpg(procs[1].pid, signal.SIGKILL)  # mid-job
        assert len(done()) < len(jobs)
        stdout, stderr = batch.communicate(timeout=600)
        assert batch.returncode == 0, stderr
    finally:
        for p in procs:
            try:
                os.killpg(p.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
    rows = read_table(out)
    assert sorted(r['job'] for r in rows) == sorted(j.id for j in jobs)  # every job once
    assert sorted(os.listdir(out)) == sorted([j.id for j in jobs] + ['table.csv'])  # no temporaries left
    by_id = {r['job']: r for r in rows}
    for job in jobs:
        summary, _ = direct(job)
        assert by_id[job.id]['status'] == 'ok'
        assert float(by_id[job.id]['final_kinetic_energy']) == pytest.approx(summary['final_kinetic_energy'], rel=1e-12)


def test_axes_over_a_materials_keys_and_a_bodys_material(tmp_path):
    layers = os.path.join(ROOT, 'config/scenes/layers.yaml')
    grid = {'materials.light.density': [400.0, 700.0], 'bodies[1].material': ['light', 'heavy']}
    jobs, options = load_spec(spec(tmp_path, base=layers, grid=grid, steps=3))
    assert len(jobs) == 4
    kinds = {}
    for job in jobs:
        sim = Simulation(scene_from_dict(job.data, source=job.source, base_dir=job.base_dir))
        kinds[(job.settings['materials.light.density'], job.settings['bodies[1].material'])] = \
            sorted(m.density for m in sim.model.materials)
    assert kinds == {(400.0, 'light'): [400.0, 1500.0], (700.0, 'light'): [700.0, 1500.0],
                     (400.0, 'heavy'): [1500.0], (700.0, 'heavy'): [1500.0]}  # both heavy: one material
    assert run_job(jobs[0], str(tmp_path), options)['status'] == 'ok'
    with pytest.raises(SpecError, match=r'materials.light.densty: unknown key; valid keys here: density'):
        load_spec(spec(tmp_path, name='bad.yaml', base=layers, grid={'materials.light.densty': [1.0]}))
    with pytest.raises(SpecError, match=r"bodies\[1\].material: 'gold' is not a material of this scene"):
        load_spec(spec(tmp_path, name='bad2.yaml', base=layers, grid={'bodies[1].material': ['gold']}))
