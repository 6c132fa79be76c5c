"""How every benchmark leaves its results: a CSV file and the same numbers as a table on stdout."""
import csv
import os


def write(rows, path, width=24):
    """Write rows (dicts with the same keys, the first one the column title) to CSV and print them."""
    keys = list(rows[0])
    write_csv(rows, path, echo=False)
    print(f"{'':{width}s}" + ''.join(_cell(r[keys[0]]) for r in rows))
    for k in keys[1:]:
        print(f'{k:{width}s}' + ''.join(_cell(r.get(k, '')) for r in rows))
    print(f'csv: {path}')


def _cell(value):
    return f'{value:12.3f}' if isinstance(value, float) else f'{value!s:>12}'


def write_csv(rows, path, echo=True):
    """Just the CSV (for a benchmark that prints its own table); the columns are every key of any row, in
    the order they first appear (a row without one leaves its cell empty)."""
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, 'w', newline='') as f:
        writer = csv.DictWriter(f, fieldnames=list(dict.fromkeys(k for r in rows for k in r)))
        writer.writeheader()
        writer.writerows(rows)
    if echo:
        print(f'csv: {path}')


def pyplot():
    """matplotlib's pyplot on the Agg backend: the benchmarks write figures to files, never to a display."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt
