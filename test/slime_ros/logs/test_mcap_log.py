"""Reading logs back: recovery of a killed writer's file, the summary, the
rerun conversion, and clear errors for files that cannot be read."""
import io
import json

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.records import Chunk, Message
from mcap.stream_reader import StreamReader, breakup_chunk

from simhelpers import record_keyframed_run, rerun_verify, rrd_rows
from slime_ros.logs import mcap_log

@pytest.fixture(scope='module')
def recorded(tmp_path_factory):
    """A 40-step keyframed run recorded to MCAP (small chunks) and rerun, with its trajectory."""
    tmp = tmp_path_factory.mktemp('log')
    record_keyframed_run(tmp, 40, '--save-every', '1', '--mcap', str(tmp / 'run.mcap'), '--chunk-bytes', '8192',
                         '--rrd', str(tmp / 'run.rrd'))
    return {'mcap': tmp / 'run.mcap', 'rrd': tmp / 'run.rrd', 'summary': json.loads((tmp / 'o/summary.json').read_text()),
            'trajectory': np.load(tmp / 'o/trajectory.npz')}


def all_messages(path):
    with open(path, 'rb') as f:
        return [(c.topic, m.log_time, m.data) for _, c, m in make_reader(f).iter_messages(log_time_order=False)]


def test_recovery_keeps_every_complete_chunk_of_a_cut_file(recorded, tmp_path):
    data = recorded['mcap'].read_bytes()
    original = all_messages(recorded['mcap'])
    summary = make_reader(io.BytesIO(data)).get_summary()
    chunks = sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
    assert len(chunks) > 5  # 8 KiB chunks: the cut points below fall inside the data
    records = StreamReader(io.BytesIO(data), emit_chunks=True).records
    per_chunk = [sum(isinstance(r, Message) for r in breakup_chunk(c)) for c in records if isinstance(c, Chunk)]
    assert len(per_chunk) == len(chunks) and sum(per_chunk) == len(original)
    for cut in np.linspace(chunks[0].chunk_start_offset + 10, len(data) - 1, 9).astype(int):
        broken = tmp_path / 'broken.mcap'
        broken.write_bytes(data[:cut])
        result = mcap_log.recover(str(broken), str(tmp_path / 'fixed.mcap'))
        fixed = all_messages(tmp_path / 'fixed.mcap')
        assert fixed == original[:len(fixed)]  # a prefix, byte for byte
        whole = sum(n for c, n in zip(chunks, per_chunk) if c.chunk_start_offset + c.chunk_length <= cut)
        assert len(fixed) >= whole, (cut, len(fixed), whole)
        assert result['messages'] == len(fixed) and result['damage'] is not None


def test_recovering_an_intact_log_keeps_everything_and_reports_no_damage(recorded, tmp_path):
    result = mcap_log.recover(str(recorded['mcap']), str(tmp_path / 'same.mcap'))
    assert result['damage'] is None
    assert all_messages(tmp_path / 'same.mcap') == all_messages(recorded['mcap'])
    info = mcap_log.summarize(str(tmp_path / 'same.mcap'))
    assert info['topics']['/slime_sim/status']['count'] == 2


def test_summary_lists_topics_counts_duration_and_the_keyframe_rms(recorded, capsys):
    info = mcap_log.summarize(str(recorded['mcap']))
    topics = info['topics']
    assert {t: m['count'] for t, m in topics.items()} == {
        '/points': 40, '/clock': 40, '/slime_sim/kinetic_energy': 40, '/slime_sim/rms': 40,
        '/slime_sim/keyframe_points': 1, '/slime_sim/keyframe_target': 1, '/slime_sim/status': 2}
    assert topics['/points']['type'] == 'sensor_msgs/msg/PointCloud2'
    assert info['duration_seconds'] == pytest.approx(39 * 0.002)
    expected = recorded['summary']['keyframes']['reached'][0]
    (hit,) = info['keyframes_reached']
    assert hit['keyframe'] == 'star' and hit['step'] == expected['step'] == 20
    assert hit['rms_spacings'] == pytest.approx(expected['rms_spacings'])
    mcap_log.print_summary(info)
    assert "keyframe 'star' at step 20" in capsys.readouterr().out


def test_unreadable_logs_are_clear_errors_that_point_at_recover(recorded, tmp_path):
    with pytest.raises(mcap_log.LogError, match='cannot open'):
        mcap_log.summarize(str(tmp_path / 'missing.mcap'))
    (tmp_path / 'text.mcap').write_text('not a log')
    with pytest.raises(mcap_log.LogError, match='not a readable MCAP file'):
        mcap_log.summarize(str(tmp_path / 'text.mcap'))
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(recorded['mcap'].read_bytes()[:20000])
    with pytest.raises(mcap_log.LogError, match='--recover'):
        list(mcap_log.messages(str(cut)))


def points_by_step(rows):
    out = {}
    for batch in rows['/slime/points']:
        for step, positions in zip(batch.column('step').to_pylist(), batch.column('Points3D:positions').to_pylist()):
            out[step] = np.array(positions, dtype=np.float32)
    return out


def check_rerun(path, recorded):
    rows = rrd_rows(path)
    steps = points_by_step(rows)
    assert sorted(steps) == list(range(1, 41))
    traj = recorded['trajectory']
    assert np.array_equal(steps[17], traj['positions'][17])
    times = [t for b in rows['/slime/points'] for t in b.column('sim_time').to_pylist()]
    assert max(times).total_seconds() == pytest.approx(40 * 0.002)
    assert sum(b.num_rows for b in rows['/metrics/rms']) == 40
    assert sum(b.num_rows for b in rows['/metrics/kinetic_energy']) == 40
    (mesh,) = rows['/keyframe/mesh']
    assert len(mesh.column('Mesh3D:vertex_positions')[0].as_py()) > 10
    (key,) = rows['/keyframe/points']
    assert len(key.column('Points3D:positions')[0].as_py()) == recorded['summary']['particles']


def test_the_run_writes_a_rerun_file_rerun_reads_back(recorded):
    check_rerun(recorded['rrd'], recorded)


def test_a_log_converts_to_the_same_rerun_content(recorded, tmp_path):
    out = tmp_path / 'converted.rrd'
    assert mcap_log.to_rerun(str(recorded['mcap']), str(out)) == 40
    check_rerun(out, recorded)
    # the log's target marker (the file as stored, posed) draws the mesh where the run drew its own outline
    (live,), (converted,) = rrd_rows(recorded['rrd'])['/keyframe/mesh'], rrd_rows(out)['/keyframe/mesh']
    vertices = [np.array(b.column('Mesh3D:vertex_positions')[0].as_py()) for b in (live, converted)]
    assert vertices[0].shape == vertices[1].shape and np.abs(vertices[0] - vertices[1]).max() < 1e-5


def test_the_rerun_file_passes_rerun_rrd_verify_and_opens_on_its_layout(recorded, tmp_path):
    from rerun.chunk import RrdReader
    passed, printed = rerun_verify(recorded['rrd'], tmp_path)
    assert passed, printed
    reader = RrdReader(str(recorded['rrd']))
    (blueprint,) = reader.blueprints()
    assert blueprint.application_id == reader.recordings()[0].application_id
    parts = {}  # blueprint component -> its values, over every blueprint entity
    for chunk in reader.stream(store=blueprint).collect().stream():
        batch = chunk.to_record_batch()
        for name in (n for n in batch.schema.names if ':' in n):
            parts.setdefault(name, []).extend(v for row in batch.column(name).to_pylist() for v in row)
    views = dict(zip(parts['ViewBlueprint:space_origin'], parts['ViewBlueprint:class_identifier']))
    assert views == {'/': '3D', '/metrics/rms': 'TimeSeries', '/metrics/kinetic_energy': 'TimeSeries'}
    assert parts['TimePanelBlueprint:timeline'] == ['step']
    assert {'+ /slime/**', '+ /keyframe/**', '- /camera/depth'} <= set(parts['ViewContents:query'])


def test_a_log_whose_mesh_file_is_gone_converts_with_the_keyframe_particles_only(recorded, tmp_path, monkeypatch):
    from slime_ros.logs import rerun_recording
    from solver.keyframes.mesh_files import load_mesh
    monkeypatch.setattr(rerun_recording, 'load_mesh', lambda path, faces: load_mesh(str(tmp_path / 'gone.stl'), faces))
    out = tmp_path / 'converted.rrd'
    assert mcap_log.to_rerun(str(recorded['mcap']), str(out)) == 40
    rows = rrd_rows(out)
    assert '/keyframe/points' in rows
    assert not any('Mesh3D:vertex_positions' in b.schema.names for b in rows.get('/keyframe/mesh', []))
