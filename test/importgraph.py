"""Which of our own modules each module imports, read with ast (nothing is imported, so no ROS is needed):
absolute and relative imports, at the top or inside a function (the lazy ones count too)."""
import ast
import os


def modules(*packages, root='.'):
    """{dotted name: file} for every module of these package directories below root (a package is its __init__)."""
    found = {}
    for package in packages:
        for folder, _dirs, files in os.walk(os.path.join(root, package)):
            for name in sorted(files):
                if name.endswith('.py'):
                    parts = os.path.relpath(os.path.join(folder, name[:-3]), root).split(os.sep)
                    found['.'.join(parts[:-1] if parts[-1] == '__init__' else parts)] = os.path.join(folder, name)
    return found


def imported(source, name, known, is_package=False):
    """The modules of `known` that module `name`, whose code is `source`, imports (itself left out).
    `from a.b import c` is a.b.c where that is a module, else a.b."""
    package = name.split('.') if is_package else name.split('.')[:-1]
    found = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = package[:len(package) - node.level + 1] if node.level else []
            base = '.'.join(base + ([node.module] if node.module else []))
            targets = [f'{base}.{alias.name}' for alias in node.names]
        else:
            continue
        for target in targets:
            while target and target not in known:
                target = target.rpartition('.')[0]
            if target and target != name:
                found.add(target)
    return found


def import_graph(*packages, root='.'):
    """{module: the modules of these packages it imports} for every module of them."""
    files = modules(*packages, root=root)
    graph = {}
    for name, path in files.items():
        with open(path, encoding='utf-8') as f:
            graph[name] = imported(f.read(), name, files, is_package=path.endswith('__init__.py'))
    return graph


def cycles(graph):
    """The import cycles a depth-first walk of the graph meets (one for each edge back into its path), each
    as its modules from the least, that one again at the end: empty exactly when the graph has no cycle."""
    found, done = [], set()

    def visit(name, path):
        for target in sorted(graph.get(name, ())):
            if target in path:
                cycle = path[path.index(target):] + [target]
                start = cycle.index(min(cycle[:-1]))
                cycle = cycle[start:-1] + cycle[:start + 1]
                if cycle not in found:
                    found.append(cycle)
            elif target not in done:
                visit(target, path + [target])
        done.add(name)

    for name in sorted(graph):
        if name not in done:
            visit(name, [name])
    return found
