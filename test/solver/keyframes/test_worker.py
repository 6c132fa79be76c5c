"""The mesh worker process: the same results as in-process; a job that costs too much CPU, needs too
much memory or kills its process is a reason naming its mesh, one that cannot get the CPU a reason naming
the machine, after which the next job runs; a machine busy on every core still gets a job done."""
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import trimesh

from solver.keyframes.correspondence import correspond
from solver.keyframes.keyframe import Keyframe, KeyframeError
from solver.keyframes.sampling import Limits, sample_keyframe
from solver.keyframes.worker import MeshWorker

STAR = os.path.abspath('config/meshes/star.stl')
TORUS = os.path.abspath('config/meshes/torus.stl')


def wait(job, timeout=120):
    end = time.monotonic() + timeout
    while not job.done():
        assert time.monotonic() < end, 'the job never finished'
        time.sleep(0.01)
    return job


@pytest.fixture
def worker():
    w = MeshWorker(seconds=60).start()
    yield w
    w.close()


def test_sampling_and_pairing_in_the_worker_equal_the_same_work_in_process(worker, rng):
    kf = Keyframe('star', STAR, step=10, fit_volume=True)
    there = wait(worker.sample(kf, 1500, 0.01, Limits())).result()
    here = sample_keyframe(kf, 1500, 0.01, Limits())
    assert np.array_equal(there.points, here.points) and there.info == here.info
    source = rng.normal(size=(800, 3))
    target = rng.normal(size=(800, 3)) + 1.0
    assert np.array_equal(wait(worker.pair(source, target)).result(), correspond(source, target))


def test_a_job_over_its_cpu_time_is_stopped_for_its_mesh_and_the_next_one_runs(tmp_path):
    sphere = trimesh.creation.icosphere(subdivisions=6, radius=0.05)
    open_mesh = trimesh.Trimesh(sphere.vertices, sphere.faces[sphere.triangles_center[:, 2] > -0.01])
    open_mesh.export(tmp_path / 'open.stl')  # 70k faces, open: winding numbers for every lattice point
    w = MeshWorker(seconds=1.0).start()
    try:
        slow = w.sample(Keyframe('open', str(tmp_path / 'open.stl'), step=10), 20000, 0.01, Limits())
        with pytest.raises(KeyframeError, match='longer than max_mesh_seconds = 1 s of CPU time') as caught:
            wait(slow).result()
        assert 'the mesh itself costs too much' in str(caught.value) and 'machine' not in str(caught.value)
        assert 1.0 < slow.cpu_seconds < 5.0 and w.restarts == 1  # counted in the child's CPU, stopped soon after
        w.seconds = 60.0  # the next job on a fresh child
        ok = w.sample(Keyframe('star', STAR, step=10, fit_volume=True), 500, 0.01, Limits())
        assert wait(ok).result().points.shape == (500, 3)
    finally:
        w.close()


def test_a_job_that_gets_no_cpu_is_stopped_for_the_machine_not_for_its_mesh(rng):
    w = MeshWorker(seconds=30.0).start()  # the start-up's limit: a loaded machine can take 3 s to load kernels
    try:
        warm = w.pair(rng.normal(size=(50, 3)), rng.normal(size=(50, 3)))
        wait(warm).result()  # the child is up and has its kernels: what follows measures only the wait
        w.seconds = 0.3
        os.kill(w._proc.pid, signal.SIGSTOP)  # as a child that a loaded machine never schedules
        job = w.pair(rng.normal(size=(50, 3)), rng.normal(size=(50, 3)))
        with pytest.raises(KeyframeError, match='waited .* for the CPU') as caught:
            wait(job, timeout=60).result()
        reason = str(caught.value)
        assert 'the machine is too busy, not the mesh' in reason and 'load average' in reason, reason
        assert job.cpu_seconds < 0.3 and job.wall_seconds > 10 * 0.3 and w.restarts == 1
        w.seconds = 30.0  # the restarted child loads its kernels again
        again = w.pair(rng.normal(size=(50, 3)), rng.normal(size=(50, 3)))
        assert wait(again).result().shape == (50,)
    finally:
        w.close()


def test_a_mesh_is_sampled_while_every_core_is_busy_with_other_processes():
    """What SCHED_IDLE starved: a worker beside as many busy processes as cores gets its share of the CPU
    (the times are bench/bench_keyframe_busy.py's; here only that the job is done, not refused)."""
    busy = [subprocess.Popen([sys.executable, '-c', 'while True: pass']) for _ in range(os.cpu_count())]
    w = MeshWorker(seconds=30.0).start()
    try:
        job = w.sample(Keyframe('torus', TORUS, step=10, fit_volume=True), 10_000, 0.01, Limits())
        assert wait(job, timeout=600).result().points.shape == (10_000, 3)
        assert 0.0 < job.cpu_seconds < 30.0
    finally:
        w.close()
        for p in busy:
            p.kill()
            p.wait()


def test_a_job_over_its_memory_is_a_reason_not_the_machine(tmp_path):
    trimesh.creation.box(extents=(0.1, 0.1, 0.1)).export(tmp_path / 'box.stl')
    w = MeshWorker(seconds=60, memory_bytes=64 << 20).start()
    try:
        huge = w.sample(Keyframe('box', str(tmp_path / 'box.stl'), step=10), 4_000_000, 0.01,
                        Limits(min_volume_ratio=1e-6))  # 4M particles: 96 MB of points alone
        with pytest.raises(KeyframeError, match='more than 64 MiB'):
            wait(huge).result()
    finally:
        w.close()


def test_a_worker_killed_under_a_job_is_a_reason_and_a_cancelled_job_is_dropped(worker, rng):
    source = rng.normal(size=(30000, 3))
    job = worker.pair(source, source[::-1].copy())
    time.sleep(0.5)
    os.kill(worker._proc.pid, signal.SIGKILL)
    with pytest.raises(KeyframeError, match='died'):
        wait(job).result()
    queued = worker.pair(source[:100], source[100:200])
    later = worker.pair(source[:100], source[200:300])
    worker.cancel(later)
    assert np.array_equal(wait(queued).result(), correspond(source[:100], source[100:200]))
    with pytest.raises(KeyframeError, match='cancelled'):
        wait(later).result()
    assert worker.pending() == 0
