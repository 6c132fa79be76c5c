"""Print the scene-file key reference (Markdown) from the schema itself.

    python scripts/scene_keys.py            # print
    python scripts/scene_keys.py --write    # replace the block in docs/scenes.md

docs/scenes.md's block between the SCENE-KEYS markers is this output; a test
checks that they agree, so no key can be accepted without being documented."""
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from solver import effects  # noqa: E402
from solver.materials import MATERIAL  # noqa: E402
from solver.scene import BODY_SHAPES, TOP  # noqa: E402
from solver.schema import REQUIRED, Section  # noqa: E402

BEGIN, END = '<!-- SCENE-KEYS:BEGIN (scripts/scene_keys.py --write) -->', '<!-- SCENE-KEYS:END -->'


def _default(spec):
    if spec.default is REQUIRED:
        return 'required'
    if spec.default is None:
        return 'null'
    if isinstance(spec.default, bool):
        return f'`{str(spec.default).lower()}`'
    if isinstance(spec.default, tuple):
        return '[' + ', '.join(f'{v:g}' for v in spec.default) + ']'
    return f'`{spec.default}`' if not isinstance(spec.default, list) else '[]'


def _rows(section, prefix):
    for name, spec in section.keys.items():
        path = f'{prefix}{name}'
        if isinstance(spec, Section):
            yield f'| `{path}` | mapping | {"optional" if spec.optional else "required"} | | | {spec.doc} |'
            yield from _rows(spec, path + '.')
        elif spec.kind == 'list' and spec.item is not None:
            yield f'| `{path}` | list | {_default(spec)} | | | {spec.doc} |'
            yield from _rows(spec.item, path + '[].')
        else:
            yield (f"| `{path}` | {spec.kind} | {_default(spec)} | {spec.describe_range().replace('|', '&#124;')} "
                   f'| {spec.describe_tested()} | {spec.doc} |')


def _table(title, section, prefix):
    head = [f'**{title}**', '', '| key | type | default | range | tested stable | meaning |',
            '|---|---|---|---|---|---|']
    return head + list(_rows(section, prefix)) + ['']


def reference():
    lines = _table('Top level', TOP, '')
    shared = set(BODY_SHAPES['box'].keys) & set(BODY_SHAPES['sphere'].keys)
    lines += _table('Every body (`bodies[]`)', Section('', {k: BODY_SHAPES['box'].keys[k] for k in BODY_SHAPES['box'].keys
                                                           if k in shared}), 'bodies[].')
    for shape, section in BODY_SHAPES.items():
        own = Section('', {k: v for k, v in section.keys.items() if k not in shared})
        lines += _table(f'`shape: {shape}`: {section.doc}', own, 'bodies[].')
    lines += _table(f'A material (`materials.<name>`, or inline in `bodies[].material`): {MATERIAL.doc}',
                    MATERIAL, 'materials.<name>.')
    for name in effects.REGISTRY:
        module = effects.load(name)
        lines += _table(f'Effect `{name}`: {module.PARAMS.doc}', module.PARAMS, f'effects.{name}.')
    return '\n'.join(lines).rstrip() + '\n'


def main():
    text = reference()
    if '--write' not in sys.argv:
        sys.stdout.write(text)
        return
    page = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), 'docs', 'scenes.md')
    with open(page, encoding='utf-8') as f:
        body = f.read()
    start, end = body.index(BEGIN) + len(BEGIN), body.index(END)
    with open(page, 'w', encoding='utf-8') as f:
        f.write(body[:start] + '\n' + text + body[end:])


if __name__ == '__main__':
    main()
