"""A batch spec: a base scene and what to vary, expanded into jobs that are all checked before any runs.

    base: ../scenes/drop.yaml          # relative to the spec file
    steps: 60                          # per job (default: the base scene's time.steps)
    grid:                              # every combination (a cartesian product)
      effects.shape_matching.lag_time: [0.05, 0.1]
      bodies[0].center: [[0, 0, 0.2], [0, 0, 0.3]]
    jobs:                              # and/or a list of single settings, each a job
      - {alpha: 0.5}
    seeds: [0, 1]                      # each setting once per seed: the start jittered (seed 0: no jitter)
    jitter: 0.05                       # spacings, the standard deviation of that jitter
    record: {mcap: false, rrd: false}  # also write each job's MCAP / rerun file, and with surface: npz (or ply)
                                       # its surfaces at the scene's surface.rate (slime-sim --surface)

A key is a scene key by its dotted path (`a.b[0].c`); a value that names a
mesh (a key ending in `mesh`) is relative to the spec file. A job's id is a
hash of its settings, so the same setting always lands in the same
directory (what makes a batch resumable).

The spec is expanded lazily: the number of jobs comes from the axes' lengths
first, and a spec over max_jobs (slime-batch --max-jobs, default MAX_JOBS)
is refused at once with the count. Then each distinct value of each axis is
checked once on the base scene (unknown keys, values out of range, missing
meshes: a bad value is named in a fraction of a second, whatever the grid),
and then every job's scene as a whole, with its memory estimate
(solver.footprint) when a limit is given. No job starts before all are
checked: a combination can fail a check that spans keys (an effect's
checks across its block, alpha against the effects named, a keyframe's
method, the memory of a spacing with a body's size) though each of its
values passed alone, and a sweep refused half-way would leave half a table."""
import copy
import hashlib
import itertools
import json
import math
import os
import re
from dataclasses import dataclass

import yaml

from slime_ros.batch import MAX_JOBS
from slime_ros.offline.runner import frames_kept
from solver import footprint
from solver.progress import QUIET
from solver.scene import SceneError, scene_from_dict

SPEC_KEYS = {'base': 'the base scene file, relative to the spec', 'steps': 'steps per job',
             'grid': 'dotted scene keys -> lists of values, every combination', 'jobs': 'a list of settings',
             'seeds': 'seeds of the start jitter (0: none)', 'jitter': 'the jitter, spacings',
             'record': '{mcap: bool, rrd: bool, surface: npz | ply}'}
PATH = re.compile(r'([A-Za-z_]\w*)|\[(\d+)\]')
KEY = re.compile(r'[A-Za-z_]\w*(\[\d+\])*(\.[A-Za-z_]\w*(\[\d+\])*)*')


class SpecError(ValueError):
    """A spec that cannot run; the message names the problem and the way out."""


@dataclass(frozen=True)
class Job:
    id: str
    settings: dict    # dotted key -> value, as given (mesh paths made absolute)
    seed: int
    steps: int
    data: dict        # the scene as a dict, settings applied
    base_dir: str
    source: str


def parse_path(key):
    """'a.b[0].c' -> ['a', 'b', 0, 'c']."""
    if not isinstance(key, str) or not KEY.fullmatch(key):
        raise SpecError(f'{key!r} is not a dotted scene key (e.g. effects.sph.sound_speed, bodies[0].center)')
    return [m.group(1) if m.group(1) is not None else int(m.group(2)) for m in PATH.finditer(key)]


def apply(data, key, value):
    """Set `key` (dotted) in the nested scene dict; a missing mapping on the way is created (the scene's own
    check then says whether the key exists), a missing list item is an error."""
    node = data
    parts = parse_path(key)
    for part, following in zip(parts, parts[1:] + [None]):
        last = following is None
        if isinstance(part, int):
            if not isinstance(node, list) or part >= len(node):
                raise SpecError(f'{key}: the base scene has no item [{part}] there')
            if last:
                node[part] = value
            else:
                node = node[part]
        else:
            if not isinstance(node, dict):
                raise SpecError(f'{key}: {part!r} is inside a value that is not a mapping')
            if last:
                node[part] = value
            else:
                node = node.setdefault(part, {} if isinstance(following, str) else [])


def _job_id(settings, seed):
    text = json.dumps({'settings': settings, 'seed': seed}, sort_keys=True)
    return hashlib.sha1(text.encode()).hexdigest()[:12]


def saved_every(steps):
    """A job keeps its positions every this many steps: ten frames a job (job.run_job)."""
    return max(1, steps // 10)


def _absolute(key, value, spec_dir):
    """A mesh value (a key ending in `mesh`) made absolute, relative to the spec file; any other as it is."""
    if key.split('.')[-1].split('[')[0] == 'mesh' and isinstance(value, str):
        return os.path.normpath(os.path.join(spec_dir, value))
    return value


def _axes(spec, spec_dir):
    """The grid (dotted key -> values, meshes absolute) and the listed jobs, checked for form."""
    grid = spec.get('grid') or {}
    if not isinstance(grid, dict):
        raise SpecError('grid: must map dotted scene keys to lists of values')
    for key, values in grid.items():
        if not isinstance(values, list) or not values:
            raise SpecError(f'grid: {key}: an axis needs a non-empty list of values, got {values!r}')
    listed = spec.get('jobs') or []
    if not isinstance(listed, list) or not all(isinstance(j, dict) for j in listed):
        raise SpecError('jobs: must be a list of mappings (dotted scene key -> value)')
    grid = {key: [_absolute(key, v, spec_dir) for v in values] for key, values in grid.items()}
    return grid, [{key: _absolute(key, v, spec_dir) for key, v in j.items()} for j in listed]


def count_jobs(grid, listed, seeds):
    """(jobs, how): the number of jobs the axes make, without making them, and the arithmetic in words."""
    combos = math.prod(len(values) for values in grid.values()) if grid else 0
    settings = combos + len(listed) or 1
    axes = ' x '.join(f'{len(v)}' for v in grid.values())
    how = (f"grid {axes} = {combos:,}" if grid else 'no grid') + f' + {len(listed)} listed'
    return settings * len(seeds), f'{how}, x {len(seeds)} seed{"s" if len(seeds) > 1 else ""}'


def _combinations(grid, listed):
    """Every setting, one at a time: the grid's product, then the listed jobs (or the base alone)."""
    if grid:
        for values in itertools.product(*grid.values()):
            yield dict(zip(grid, values))
    yield from listed
    if not grid and not listed:
        yield {}  # the base scene alone (e.g. only seeds vary)


def _scene(path, base_data, base, settings):
    """The base scene with `settings` applied, validated (its camera too): (data, Scene) or SpecError."""
    data = copy.deepcopy(base_data)
    for key, value in settings.items():
        try:
            apply(data, key, value)
        except SpecError as exc:
            raise SpecError(f'{path}: {exc}') from None
    try:
        scene = scene_from_dict(data, source=f'{path} job {settings}', base_dir=os.path.dirname(base))
        if scene.camera is not None:  # its pose and intrinsics too, not only its keys
            from solver.surface.views import checked_camera
            checked_camera(scene.camera, scene.source)
    except SceneError as exc:
        raise SpecError(str(exc)) from None
    return data, scene


def _read(path):
    """The spec mapping, its base scene's path and data, seeds, jitter and record block, all checked."""
    with open(path, encoding='utf-8') as f:
        spec = yaml.safe_load(f)
    if not isinstance(spec, dict):
        raise SpecError(f'{path}: a spec is a mapping with keys: {", ".join(SPEC_KEYS)}')
    unknown = sorted(set(spec) - set(SPEC_KEYS))
    if unknown:
        raise SpecError(f'{path}: unknown key(s) {", ".join(unknown)}; valid: '
                        + '; '.join(f'{k} ({doc})' for k, doc in SPEC_KEYS.items()))
    spec_dir = os.path.dirname(os.path.abspath(path))
    if 'base' not in spec:
        raise SpecError(f'{path}: base: missing (the scene file the jobs start from)')
    base = os.path.normpath(os.path.join(spec_dir, spec['base']))
    if not os.path.isfile(base):
        raise SpecError(f'{path}: base: {spec["base"]!r} does not exist (looked for {base})')
    with open(base, encoding='utf-8') as f:
        base_data = yaml.safe_load(f)
    seeds = spec.get('seeds', [0])
    if not isinstance(seeds, list) or not seeds or not all(isinstance(s, int) and s >= 0 for s in seeds):
        raise SpecError(f'{path}: seeds: a non-empty list of integers >= 0, got {seeds!r}')
    jitter = spec.get('jitter', 0.05)
    if not isinstance(jitter, (int, float)) or not 0 <= jitter <= 1:
        raise SpecError(f'{path}: jitter: spacings in [0, 1], got {jitter!r}')
    record = spec.get('record') or {}
    if not isinstance(record, dict) or set(record) - {'mcap', 'rrd', 'surface'}:
        raise SpecError(f'{path}: record: a mapping with mcap and/or rrd (true or false) and surface (npz or ply), '
                        f'got {record!r}')
    if record.get('surface') not in (None, False, 'npz', 'ply'):
        raise SpecError(f"{path}: record.surface: npz or ply (or leave it out), got {record['surface']!r}")
    return spec, spec_dir, base, base_data, seeds, jitter, record


def load_spec(path, max_jobs=MAX_JOBS, memory=None, progress=QUIET):
    """The spec's jobs (list of Job) and its record settings; SpecError for anything that would not run.

    memory: None (no memory check), or (limit in bytes or None, whether this machine's available memory
    bounds it too): each job's estimate is checked against it (footprint.check).
    progress: solver.progress's kind, told the two checks."""
    spec, spec_dir, base, base_data, seeds, jitter, record = _read(path)
    grid, listed = _axes(spec, spec_dir)
    total, how = count_jobs(grid, listed, seeds)
    if total > max_jobs:
        raise SpecError(f'{path}: the spec makes {total:,} jobs ({how}), over --max-jobs {max_jobs:,}; thin an '
                        'axis, split the spec, or raise --max-jobs')
    steps = spec.get('steps')
    if steps is not None and (not isinstance(steps, int) or isinstance(steps, bool) or steps < 1):
        raise SpecError(f'{path}: steps: a whole number >= 1, got {steps!r}')
    values = [(key, value) for key, axis in grid.items() for value in _distinct(axis)]
    with progress.stage("checking each axis' values on the base scene", len(values)) as advance:
        for key, value in values:
            _scene(path, base_data, base, {key: value})
            advance(1)
    jobs = []
    with progress.stage('checking every job', total // len(seeds)) as advance:
        for settings in _combinations(grid, listed):
            data, scene = _scene(path, base_data, base, settings)
            job_steps = steps or scene.time.steps
            if memory is not None:
                limit, local = memory
                fp = footprint.estimate(scene, frames_kept=frames_kept(job_steps, saved_every(job_steps)))
                try:
                    footprint.check(fp, scene, limit, local=local)
                except footprint.TooBig as exc:
                    raise SpecError(str(exc)) from None
            for seed in seeds:
                jobs.append(Job(_job_id(settings, seed), settings, seed, job_steps, data, os.path.dirname(base),
                                f'{os.path.basename(path)}: {json.dumps(settings)} seed {seed}'))
            advance(1)
    return jobs, {'mcap': bool(record.get('mcap')), 'rrd': bool(record.get('rrd')), 'jitter': float(jitter),
                  'surface': record.get('surface') or None}


def _distinct(values):
    """The values of an axis, each once (equal as JSON)."""
    seen = {}
    for value in values:
        seen.setdefault(json.dumps(value, sort_keys=True, default=str), value)
    return list(seen.values())
