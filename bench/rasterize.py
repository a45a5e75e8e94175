#!/usr/bin/env python3
"""An occupancy grid of a polygon, as map_saver would write it of that world.

A pixel is free when its whole square lies inside the polygon (its four corners do, and no edge is
diagonal), occupied when it is not free but lies within 2 pixels of a free one (the wall faces lie
inside those pixels), and unknown otherwise. The grid's origin is moved by OFFSET so that the
polygon's faces fall inside pixels, not on their edges. Writes PREFIX.pgm and PREFIX.yaml.

Usage: bench/rasterize.py MAP.poly RESOLUTION OFFSET PREFIX
(e.g. fdml generate-scene --campus --columns 2 --rows 2 --seed 5 --out c22.poly, then
bench/rasterize.py c22.poly 0.05 0.02 office: a 62 m floor of rooms, 1241 x 1241 pixels.)
"""
import os
import sys

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view


def read_poly(path):
    rings, ring = [], []
    for line in open(path):
        line = line.strip()
        if line.startswith('#'):
            continue
        if not line:
            if ring:
                rings.append(np.array(ring))
                ring = []
            continue
        ring.append([float(v) for v in line.split()])
    if ring:
        rings.append(np.array(ring))
    return rings


def main():
    if len(sys.argv) != 5:
        sys.exit(__doc__)
    rings = read_poly(sys.argv[1])
    res, offset, prefix = float(sys.argv[2]), float(sys.argv[3]), sys.argv[4]
    segments = np.vstack([np.hstack([r, np.roll(r, -1, axis=0)]) for r in rings])
    if np.any((segments[:, 0] != segments[:, 2]) & (segments[:, 1] != segments[:, 3])):
        sys.exit('rasterize.py: the polygon has diagonal edges; only axis-aligned ones are traced exactly')
    points = np.vstack(rings)
    x0, y0 = points.min(0) - 1.0 - offset
    x1, y1 = points.max(0) + 1.0
    w, h = int(np.ceil((x1 - x0) / res)), int(np.ceil((y1 - y0) / res))
    # Inside tests at the pixel corners, row by row: the parity of the crossings to the right.
    xs = x0 + np.arange(w + 1) * res
    inside = np.zeros((h + 1, w + 1), bool)
    for j in range(h + 1):
        y = y0 + j * res
        s = segments[(segments[:, 1] <= y) != (segments[:, 3] <= y)]
        xc = s[:, 0] + (y - s[:, 1]) * (s[:, 2] - s[:, 0]) / (s[:, 3] - s[:, 1])
        inside[j] = (xc[None, :] > xs[:, None]).sum(1) % 2 == 1
    free = inside[:-1, :-1] & inside[1:, :-1] & inside[:-1, 1:] & inside[1:, 1:]
    near = sliding_window_view(np.pad(free, 2), (5, 5)).any(axis=(2, 3))
    img = np.full((h, w), 205, np.uint8)
    img[near & ~free] = 0
    img[free] = 254
    with open(prefix + '.pgm', 'wb') as f:
        f.write(b'P5\n%d %d\n255\n' % (w, h) + img[::-1].tobytes())  # the first row at the top
    with open(prefix + '.yaml', 'w') as f:
        f.write(f'image: {os.path.basename(prefix)}.pgm\nresolution: {res}\norigin: [{x0}, {y0}, 0.0]\n'
                'negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n')
    print(f'{prefix}: {w} x {h} pixels, {int(free.sum())} free, {int((near & ~free).sum())} occupied')


if __name__ == '__main__':
    main()
