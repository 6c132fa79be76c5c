"""Reading keyframe mesh files that may come from an untrusted sender.

Every byte a mesh pulls in counts: the file itself and whatever it references
(a glTF's buffers and images, an OBJ's material library and textures) are
read through one budget of `max_bytes`, only from regular files (a FIFO,
device or socket would block or never end), and only below the allowed roots
(a reference cannot climb out through `..` or a symlink)."""
import io
import os
import stat
from pathlib import Path

import numpy as np

from .keyframe import KeyframeError

FORMATS = ('.stl', '.obj', '.ply', '.glb', '.gltf', '.off')


def inside_roots(path, roots):
    """True if the real path of `path` lies below one of the (real) roots."""
    real = os.path.realpath(path)
    return any(os.path.commonpath([real, root]) == root for root in (os.path.realpath(r) for r in roots))


class ByteBudget:
    """Reads regular files below the roots, refusing once `max_bytes` are spent."""

    def __init__(self, max_bytes, roots=None):
        self.max_bytes = max_bytes
        self.roots = roots
        self.spent = 0

    def read(self, path, what='mesh'):
        if self.roots is not None and not inside_roots(path, self.roots):
            raise KeyframeError(f'{what} {path!r} is outside the allowed roots; keep every file a mesh '
                                'references beside it, below allowed_mesh_roots')
        try:  # O_NONBLOCK: opening a FIFO must not wait for a writer; fstat then refuses it
            fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, 'O_CLOEXEC', 0))
        except FileNotFoundError:
            raise KeyframeError(f'{what} {path!r} does not exist (give a local file path)') from None
        except OSError as exc:
            raise KeyframeError(f'{what} {path!r} cannot be opened: {exc.strerror}') from None
        with os.fdopen(fd, 'rb') as f:
            info = os.fstat(f.fileno())
            if not stat.S_ISREG(info.st_mode):
                raise KeyframeError(f'{what} {path!r} is not a regular file (a FIFO, device, socket or '
                                    'directory); only regular files are read')
            if self.spent + info.st_size > self.max_bytes:
                raise KeyframeError(f'{what} {path!r}: the mesh and the files it references come to '
                                    f'{self.spent + info.st_size} bytes, over max_mesh_bytes = {self.max_bytes}')
            data = f.read(min(info.st_size, self.max_bytes - self.spent) + 1)  # +1: did it grow?
        if self.spent + len(data) > self.max_bytes:  # it grew while being read
            raise KeyframeError(f'{what} {path!r} is over max_mesh_bytes = {self.max_bytes}')
        self.spent += len(data)
        return data


def _resolver(budget, directory):
    """A trimesh resolver that serves referenced files through the budget, relative to `directory`."""
    import trimesh

    class Guarded(trimesh.resolvers.Resolver):
        def __init__(self, parent):
            self.parent = parent

        def get(self, name):
            name = name.strip()
            if '://' in name:
                raise KeyframeError(f'mesh references {name!r}: only files beside the mesh are read, '
                                    'never a URL')
            return budget.read(str(Path(self.parent) / name), 'referenced file')

        def namespaced(self, namespace):
            return Guarded(str(Path(self.parent) / namespace))

        def keys(self):
            return iter(())

        def write(self, name, data):
            raise KeyframeError('mesh loading never writes files')

    return Guarded(directory)


def load_mesh(path, max_faces=2_000_000, max_bytes=1 << 31, roots=None):
    """A trimesh.Trimesh from a local file, or a KeyframeError saying why not.

    `roots` (None: anywhere) bounds the file and everything it references."""
    import trimesh

    ext = os.path.splitext(path)[1].lower()
    if ext not in FORMATS:
        raise KeyframeError(f"mesh {path!r}: unsupported format {ext or '(none)'}; use one of {', '.join(FORMATS)}")
    budget = ByteBudget(max_bytes, roots)
    data = budget.read(path)
    try:
        mesh = trimesh.load(io.BytesIO(data), file_type=ext[1:], force='mesh',
                            resolver=_resolver(budget, os.path.dirname(os.path.realpath(path))))
    except KeyframeError:
        raise
    except UnicodeDecodeError as exc:
        raise KeyframeError(f'mesh {path!r} is a text format but its text is not readable ({exc.reason}); '
                            'save it as UTF-8 or as binary') from None
    except Exception as exc:  # trimesh raises many kinds for unreadable files
        cause = exc.__context__ if isinstance(exc.__context__, KeyframeError) else None
        if cause is not None:
            raise cause from None
        raise KeyframeError(f'mesh {path!r} could not be read: {exc}') from exc
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise KeyframeError(f'mesh {path!r} has no triangles')
    if len(mesh.faces) > max_faces:
        raise KeyframeError(f'mesh {path!r} has {len(mesh.faces)} faces, over the limit of {max_faces}; '
                            'decimate it first')
    if not np.isfinite(mesh.vertices).all():
        raise KeyframeError(f'mesh {path!r} has non-finite vertices')
    return mesh
