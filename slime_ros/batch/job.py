"""One batch job, as a worker runs it: the offline runner into DIR/<job id>/, written atomically.

Everything goes into a hidden temporary directory beside it first and is
renamed into place at the end (one rename, atomic on a POSIX file system), so
a job killed half-way leaves no directory that looks finished. A job whose
directory already holds summary.json is done and is not run again; if two
attempts of the same job race (a worker thought lost, then back), the
second rename finds the first's result and keeps it. A failure is written
as error.json the same way, and is run again by the next invocation."""
import json
import os
import shutil
import tempfile
import traceback

import numpy as np

from slime_ros.batch.spec import saved_every
from slime_ros.offline import runner
from slime_ros.offline.surface_files import SurfaceWriter
from solver.scene import scene_from_dict
from solver.simulation import Simulation

SUMMARY, ERROR = 'summary.json', 'error.json'


def clean_temporaries(out_dir, job_ids):
    """Remove what killed attempts of these jobs left (their hidden temporary directories)."""
    ids = set(job_ids)
    for name in os.listdir(out_dir):
        if name.startswith('.') and name[1:].split('.')[0] in ids:
            shutil.rmtree(os.path.join(out_dir, name), ignore_errors=True)


def finished(out_dir, job_id):
    return os.path.isfile(os.path.join(out_dir, job_id, SUMMARY))


def read(out_dir, job_id):
    """The job's summary, or its error record, or None if it never finished either way."""
    for name in (SUMMARY, ERROR):
        path = os.path.join(out_dir, job_id, name)
        if os.path.isfile(path):
            with open(path, encoding='utf-8') as f:
                return json.load(f)
    return None


def jitter_start(sim, seed, spacings):
    """Move every particle by a seeded normal offset (standard deviation `spacings` spacings); seed 0: none."""
    if seed and spacings:
        rng = np.random.default_rng(seed)
        sim.state.x += rng.normal(scale=spacings * sim.model.spacing, size=sim.state.x.shape).astype(sim.state.x.dtype)


def _execute(job, options, tmp):
    scene = scene_from_dict(job.data, source=job.source, base_dir=job.base_dir)
    sim = Simulation(scene)
    jitter_start(sim, job.seed, options['jitter'])
    surface = options.get('surface')
    views = runner.views_for(scene, sim, surface, recorded=options['mcap'] or options['rrd'])
    log = record = None
    if options['mcap'] or options['rrd']:
        from slime_ros.logs.mcap_settings import CHUNK_BYTES, COMPRESSIONS
        from slime_ros.logs.run_log import RunLog
        from slime_ros.topics.outputs import StepOutputs
        log = RunLog(os.path.join(tmp, 'run.mcap') if options['mcap'] else None,
                     os.path.join(tmp, 'run.rrd') if options['rrd'] else None, COMPRESSIONS[0], CHUNK_BYTES,
                     radius=0.5 * sim.model.spacing, views=runner.views_shown(views))
        outputs = StepOutputs()
        record = lambda frame: log.frame(outputs, frame)  # noqa: E731
    writer = SurfaceWriter(tmp, surface) if surface else None
    try:
        summary, steps, saved = runner.run(sim, job.steps, saved_every(job.steps), progress=False,
                                           on_frame=runner.both(record, writer), tune_threads=False, threads=1,
                                           views=views)  # one numba thread per job
    finally:
        if log is not None:
            log.finish()
    if writer is not None:
        summary['surfaces'] = {k: os.path.basename(v) if k in ('npz', 'ply') else v
                               for k, v in writer.finish().items()}  # relative: tmp is renamed into place
    np.savez_compressed(os.path.join(tmp, 'trajectory.npz'), steps=steps, dt=sim.dt, **runner.trajectory_arrays(saved))
    summary.update(job=job.id, settings=job.settings, seed=job.seed, status='unstable' if summary['unstable'] else 'ok')
    return summary


def _write_json(directory, name, data):
    with open(os.path.join(directory, name), 'w', encoding='utf-8') as f:
        json.dump(data, f, indent=2, default=str)


def _failure(job, exc):
    return {'job': job.id, 'settings': job.settings, 'seed': job.seed, 'status': 'failed',
            'error': f'{type(exc).__name__}: {exc}', 'traceback': ''.join(traceback.format_exception(exc))}


def _place(out_dir, job, record, name, tmp):
    """Write the record into `tmp` and rename it into place; returns what is in place after."""
    final = os.path.join(out_dir, job.id)
    _write_json(tmp, name, record)
    os.chmod(tmp, 0o755)  # mkdtemp's 0700 would hide the result from everyone else
    if os.path.isdir(final) and not finished(out_dir, job.id):
        shutil.rmtree(final)  # an earlier failure's record: replaced by this attempt
    try:
        os.rename(tmp, final)
    except OSError:  # another attempt finished first: keep its result
        return read(out_dir, job.id)
    return record


def run_job(job, out_dir, options):
    """Run `job` (spec.Job) unless it is finished; returns its summary or error record."""
    if finished(out_dir, job.id):
        return read(out_dir, job.id)
    tmp = tempfile.mkdtemp(prefix=f'.{job.id}.', dir=out_dir)
    try:
        try:
            record, name = _execute(job, options, tmp), SUMMARY
        except Exception as exc:  # recorded, and the sweep goes on
            record, name = _failure(job, exc), ERROR
        return _place(out_dir, job, record, name, tmp)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def record_failure(out_dir, job, exc):
    """Record a job that never returned (its workers died, say) as run_job records a failure."""
    tmp = tempfile.mkdtemp(prefix=f'.{job.id}.', dir=out_dir)
    try:
        return _place(out_dir, job, _failure(job, exc), ERROR, tmp)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
