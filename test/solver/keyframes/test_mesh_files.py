"""Reading untrusted mesh files: every byte counted, regular files only, references kept in the roots."""
import json
import os

import pytest
import trimesh

from solver.keyframes.keyframe import KeyframeError
from solver.keyframes.mesh_files import ByteBudget, inside_roots, load_mesh


def gltf_box(tmp_path, name='box'):
    """A box as .gltf with external buffers: (its JSON, the buffer files)."""
    trimesh.creation.box(extents=(0.05, 0.05, 0.05)).export(tmp_path / f'{name}.gltf')
    doc = json.loads((tmp_path / f'{name}.gltf').read_text())
    return doc, [tmp_path / b['uri'] for b in doc['buffers']]


def test_a_gltf_and_its_buffers_load_and_count_against_one_budget(tmp_path):
    doc, buffers = gltf_box(tmp_path)
    mesh = load_mesh(str(tmp_path / 'box.gltf'), roots=[str(tmp_path)])
    assert mesh.volume == pytest.approx(0.05 ** 3)
    total = os.path.getsize(tmp_path / 'box.gltf') + sum(os.path.getsize(b) for b in buffers)
    load_mesh(str(tmp_path / 'box.gltf'), max_bytes=total)  # exactly enough
    with pytest.raises(KeyframeError, match='over max_mesh_bytes'):
        load_mesh(str(tmp_path / 'box.gltf'), max_bytes=total - 1)  # the last buffer tips it over


def test_a_sparse_two_gigabyte_buffer_is_refused_before_it_is_read(tmp_path):
    doc, _ = gltf_box(tmp_path)
    with open(tmp_path / 'huge.bin', 'wb') as f:
        f.truncate(2 * 10**9)
    doc['buffers'][0]['uri'] = 'huge.bin'
    (tmp_path / 'huge.gltf').write_text(json.dumps(doc))
    with pytest.raises(KeyframeError, match='over max_mesh_bytes = 1000000'):
        load_mesh(str(tmp_path / 'huge.gltf'), max_bytes=10**6)


@pytest.mark.parametrize('uri, words', [('../outside.bin', 'outside the allowed roots'),
                                        ('fifo.bin', 'not a regular file'),
                                        ('http://example.com/x.bin', 'never a URL')])
def test_references_outside_the_roots_fifos_and_urls_are_refused(tmp_path, uri, words):
    inner = tmp_path / 'meshes'
    inner.mkdir()
    doc, _ = gltf_box(inner)
    (tmp_path / 'outside.bin').write_bytes(b'\0' * 64)
    os.mkfifo(inner / 'fifo.bin')
    doc['buffers'][0]['uri'] = uri
    (inner / 'bad.gltf').write_text(json.dumps(doc))
    with pytest.raises(KeyframeError, match=words):
        load_mesh(str(inner / 'bad.gltf'), roots=[str(inner)])


def test_a_symlink_escaping_the_roots_is_outside_them(tmp_path):
    (tmp_path / 'inner').mkdir()
    (tmp_path / 'secret.stl').write_bytes(b'solid x\nendsolid x\n')
    os.symlink(tmp_path / 'secret.stl', tmp_path / 'inner' / 'link.stl')
    assert not inside_roots(str(tmp_path / 'inner' / 'link.stl'), [str(tmp_path / 'inner')])
    with pytest.raises(KeyframeError, match='outside the allowed roots'):
        ByteBudget(10**6, [str(tmp_path / 'inner')]).read(str(tmp_path / 'inner' / 'link.stl'))


def test_a_fifo_mesh_is_refused_without_waiting_for_a_writer(tmp_path):
    os.mkfifo(tmp_path / 'pipe.stl')
    with pytest.raises(KeyframeError, match='not a regular file'):
        load_mesh(str(tmp_path / 'pipe.stl'))


@pytest.mark.parametrize('ext', ['obj', 'stl'])
def test_a_text_mesh_with_latin_1_characters_loads(tmp_path, ext):
    box = trimesh.creation.box(extents=(0.05, 0.05, 0.05))
    text = box.export(file_type='obj' if ext == 'obj' else 'stl_ascii')
    text = text.decode() if isinstance(text, bytes) else text
    data = ('# crème brûlée\n' + text if ext == 'obj' else text.replace('solid', 'solid façade', 1)).encode('latin-1')
    (tmp_path / f'latin.{ext}').write_bytes(data)
    with pytest.raises(UnicodeDecodeError):
        data.decode('utf-8')  # really not UTF-8
    assert load_mesh(str(tmp_path / f'latin.{ext}')).volume == pytest.approx(0.05 ** 3)
