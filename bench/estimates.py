#!/usr/bin/env python3
"""The estimates' quality and the time of their stage, to compare two builds of the Python module.

Polygons: random poses in each bundled polygon, six readings a quarter turn apart, exact and with
uniform noise of +-1 cm (tolerance 1 cm), n = 200. Grids: the queries that
`fdml bench --real-maps --save-queries DIR` wrote (MAP_POSE.json, with their truth), read with
map_server's meaning, n = 256. One line per query: map, query, components, best loss, the best
estimate's distance from the truth (m), and the estimates stage's time (ms).

Usage: bench/estimates.py run MODULE_DIR [QUERY_DIR] > A.txt   (MODULE_DIR: a build's python/)
       bench/estimates.py compare A.txt B.txt
"""
import glob
import json
import math
import os
import random
import statistics
import sys

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), '..')
POLYGONS = ['lab_lidar.poly', 'checkpoint.poly', 'lab.poly', 'scene01.poly']
GRIDS = ['depot', 'warehouse', 'tb3_sandbox', 'aws_small_warehouse']


def polygon_queries(fdml, name, noise, count, seed=7):
    path = os.path.join(ROOT, 'data', 'maps', name)
    localizer, w = fdml.Localizer(path), fdml.Workspace.load(path)
    x0, x1, y0, y1 = w.bbox
    rng = random.Random(seed)
    queries = []
    while len(queries) < count:
        x, y, th = rng.uniform(x0, x1), rng.uniform(y0, y1), rng.uniform(-math.pi, math.pi)
        if not w.contains(x, y):
            continue
        ms = [[0, 0, k * math.pi / 4, localizer.predict(x, y, th, 0, 0, k * math.pi / 4) + rng.uniform(-noise, noise)]
              for k in range(6)]
        if all(math.isfinite(m[3]) and m[3] >= 0 for m in ms):
            queries.append((ms, (x, y), noise))
    return localizer, queries


def run(module_dir, query_dir):
    sys.path.insert(0, module_dir)
    import fdml
    cases = []
    for name in POLYGONS:
        for noise in (0.0, 0.01):
            localizer, queries = polygon_queries(fdml, name, noise, 30)
            cases.append((f'{name}~{noise:g}', localizer, queries, 200))
    for name in GRIDS if query_dir else []:
        queries = []
        for f in sorted(glob.glob(os.path.join(query_dir, f'{name}_*.json'))):
            q = json.load(open(f))
            queries.append(([m['motion'] + [m['distance']] for m in q['measurements']], q['truth'], q['tolerance']))
        if queries:
            cases.append((name, fdml.Localizer(os.path.join(ROOT, 'data', 'maps', 'ros', f'{name}.yaml')), queries, 256))
    for label, localizer, queries, n in cases:
        localizer.prepare(resolution=n)
        for i, (ms, truth, tol) in enumerate(queries):
            r = localizer.localize(ms, resolution=n, tolerance=tol)
            e = r.estimates[0]
            print(label, i, r.components, f'{r.losses[0]:.6e}', f'{math.hypot(e[0] - truth[0], e[1] - truth[1]):.4f}',
                  f"{r.timings_ms['estimates']:.3f}")


def compare(a_path, b_path):
    rows = lambda p: [l.split() for l in open(p)]
    a, b = rows(a_path), rows(b_path)
    for label in dict.fromkeys(r[0] for r in a):
        pairs = [(x, y) for x, y in zip(a, b) if x[0] == label and y[0] == label and x[1] == y[1]]
        la, lb = [float(x[3]) for x, _ in pairs], [float(y[3]) for _, y in pairs]
        worse = sum(q > p * (1 + 1e-6) + 1e-20 for p, q in zip(la, lb))
        better = sum(q < p * (1 - 1e-6) - 1e-20 for p, q in zip(la, lb))
        ta, tb = [float(x[5]) for x, _ in pairs], [float(y[5]) for _, y in pairs]
        geo = math.exp(statistics.mean(math.log((q + 1e-12) / (p + 1e-12)) for p, q in zip(la, lb)))
        print(f'{label:22s} {len(pairs):3d} queries  stage ms median {statistics.median(ta):.2f} -> '
              f'{statistics.median(tb):.2f}  best loss worse {worse}, better {better}, geometric mean ratio {geo:.3f}')


if __name__ == '__main__':
    if len(sys.argv) >= 3 and sys.argv[1] == 'run':
        run(os.path.abspath(sys.argv[2]), sys.argv[3] if len(sys.argv) > 3 else None)
    elif len(sys.argv) == 4 and sys.argv[1] == 'compare':
        compare(sys.argv[2], sys.argv[3])
    else:
        sys.exit(__doc__)
