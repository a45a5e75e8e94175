#!/usr/bin/env python3
"""Soundness sweep on rough worlds of a map_server grid, at the command line's resolution.

Each occupied pixel that touches a free one gets faces of its own: from each free side, a strip
0-3 quarters of a pixel deep is cleared (a square from each free corner), drawn per pixel, so that
faces are jagged pixel by pixel, as (M2) of proofs/04 allows and uniform growth never makes them.
The world is that 4x-upsampled grid, read by fdml's own map_server reader (its nominal map). Poses
stand on free pixels of the robot's region R (the 8-connected region of free and unknown pixels
holding the largest free 4-component, (M3)); six readings a quarter turn apart, some after short
moves, with uniform noise within the tolerance; each is localized on the original grid under
map_server's meaning (n = 256, tolerance 0.01 m) and the truth must lie in a voxel of the cloud.

Usage: bench/rough_worlds.py [--errors] MAP.yaml SEED TRIALS [ORIGIN_X ORIGIN_Y YAW]
--errors: each trial may also have a relative tolerance (noise up to it), motion tolerances (the
moves made off by up to them) and one outlier reading (a random distance, one outlier allowed).
(needs the Python module in build/python: scripts/build -DFDML_WITH_PYTHON=ON). Prints one line per
lost truth (its query saved as lost_*.json in the working directory) and a summary line.
"""
import json
import math
import os
import random
import sys
import tempfile
import time
from collections import deque

import numpy as np
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', 'build', 'python'))
import fdml



def read_pgm(path):
    """A binary PGM (P5, 8 bits) as rows of bytes, the first row at the top."""
    data = open(path, 'rb').read()
    fields, i = [], 0
    while len(fields) < 4:
        while data[i:i + 1].isspace():
            i += 1
        if data[i:i + 1] == b'#':
            i = data.index(b'\n', i)
            continue
        j = i
        while not data[j:j + 1].isspace():
            j += 1
        fields.append(data[i:j])
        i = j
    width, height = int(fields[1]), int(fields[2])
    return np.frombuffer(data[i + 1:i + 1 + width * height], dtype=np.uint8).reshape(height, width).copy()


def parse_yaml(path):
    """The flat keys of a map_server YAML file, as strings."""
    keys = {}
    for line in open(path):
        if ':' in line and not line.strip().startswith('#'):
            k, v = line.split(':', 1)
            keys[k.strip()] = v.split('#')[0].strip()
    return keys


errors = '--errors' in sys.argv
if errors:
    sys.argv.remove('--errors')
src, seed, trials = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
rng = random.Random(seed)
y = parse_yaml(src)
img = read_pgm(os.path.join(os.path.dirname(src), y['image']))
res = float(y['resolution'])
origin = [float(v) for v in y['origin'].strip('[]').split(',')]
if len(sys.argv) > 4:
    origin = [float(v) for v in sys.argv[4:7]]
negate = int(y.get('negate', 0))
p = (img.astype(float) if negate else (255 - img.astype(float))) / 255.0
occ = p > float(y['occupied_thresh'])
free = p < float(y['free_thresh'])
H, W = img.shape
U = 4
free_sub = np.repeat(np.repeat(free, U, 0), U, 1)  # True = free, U × U sub-pixels a pixel


def inside(r, c):
    return 0 <= r < H and 0 <= c < W


def rough_pixel(r, c):
    """Clears strips 0-3 quarters deep from each free side of pixel (r, c), leaving a row or column
    between opposite ones, and a square from each free corner; a pixel cleared whole gets its centre
    sub-pixel back, so that it still holds a point of an obstacle (M5)."""
    def is_free(dr, dc):
        return inside(r + dr, c + dc) and free[r + dr, c + dc]
    up, down, left, right = is_free(-1, 0), is_free(1, 0), is_free(0, -1), is_free(0, 1)
    block = free_sub[r * U:(r + 1) * U, c * U:(c + 1) * U]
    t_up = rng.randint(0, U - 1) if up else 0
    t_down = rng.randint(0, U - 1 - t_up) if down else 0
    t_left = rng.randint(0, U - 1) if left else 0
    t_right = rng.randint(0, U - 1 - t_left) if right else 0
    block[:t_up, :] = True
    block[U - t_down:, :] = True  # an empty slice when t_down is 0
    block[:, :t_left] = True
    block[:, U - t_right:] = True
    for dr, dc in [(-1, -1), (-1, 1), (1, -1), (1, 1)]:
        if is_free(dr, dc):
            t = rng.randint(0, U - 1)
            if t:
                block[slice(0, t) if dr < 0 else slice(U - t, U), slice(0, t) if dc < 0 else slice(U - t, U)] = True
    if block.all():  # corners from both sides cleared it: keep a point of the obstacle (M5)
        block[U // 2, U // 2] = False


padded = np.pad(free, 1)
touches_free = np.zeros_like(free)
for dr in (-1, 0, 1):
    for dc in (-1, 0, 1):
        touches_free |= padded[1 + dr:1 + dr + H, 1 + dc:1 + dc + W]
for r, c in np.argwhere(touches_free & ~free):
    rough_pixel(r, c)


def write_map_yaml(path, image, resolution, negate, occupied_thresh, free_thresh):
    """A map_server YAML file for `image`, placed at `origin`."""
    with open(path, 'w') as f:
        f.write(f'image: {image}\nresolution: {resolution!r}\n'
                f'origin: [{origin[0]!r}, {origin[1]!r}, {origin[2]!r}]\nnegate: {negate}\n'
                f'occupied_thresh: {occupied_thresh}\nfree_thresh: {free_thresh}\n')


tmp = os.path.join(tempfile.mkdtemp(prefix='fdml-rough-'), 'world')
with open(tmp + '.pgm', 'wb') as f:
    f.write(b'P5\n%d %d\n255\n' % (W * U, H * U))
    f.write(np.where(free_sub, 254, 0).astype(np.uint8).tobytes())
write_map_yaml(tmp + '.yaml', os.path.basename(tmp) + '.pgm', res / U, 0, 0.65, 0.196)
gy = tmp + '_grid.yaml'  # the bundled grid, placed at `origin` too
write_map_yaml(gy, os.path.abspath(os.path.join(os.path.dirname(src), y['image'])), res, negate,
               y['occupied_thresh'], y['free_thresh'])
world = fdml.Localizer(tmp + '.yaml')
grid = fdml.Localizer(gy)


def label(mask, eight):
    """Connected components of `mask` (4- or 8-neighbours): labels and sizes."""
    labels = np.full(mask.shape, -1, dtype=np.int32)
    sizes = []
    steps = [(-1, 0), (1, 0), (0, -1), (0, 1)] + ([(-1, -1), (-1, 1), (1, -1), (1, 1)] if eight else [])
    for r0, c0 in np.argwhere(mask):
        if labels[r0, c0] >= 0:
            continue
        queue = deque([(r0, c0)])
        labels[r0, c0] = len(sizes)
        size = 0
        while queue:
            r, c = queue.popleft()
            size += 1
            for dr, dc in steps:
                rr, cc = r + dr, c + dc
                if inside(rr, cc) and mask[rr, cc] and labels[rr, cc] < 0:
                    labels[rr, cc] = len(sizes)
                    queue.append((rr, cc))
        sizes.append(size)
    return labels, sizes


# (M3): the robot stands in R, the 8-connected region of free and unknown pixels that holds the
# largest free 4-component (fdml's default region); its free pixels are where poses are drawn.
free_labels, free_sizes = label(free, False)
largest = np.argwhere(free_labels == int(np.argmax(free_sizes)))[0]
region_labels, _ = label(free | ~occ, True)
region_free = np.argwhere(free & (region_labels == region_labels[largest[0], largest[1]]))


def in_cloud(cloud, x, y, theta):
    """Whether a voxel of the cloud ((N, 6) bounds) holds the pose, θ taken modulo 2π."""
    xy = (cloud[:, 0] <= x) & (x <= cloud[:, 1]) & (cloud[:, 2] <= y) & (y <= cloud[:, 3])
    turns = np.zeros(len(cloud), dtype=bool)
    for t in (theta - 2 * math.pi, theta, theta + 2 * math.pi):
        turns |= (cloud[:, 4] <= t) & (t <= cloud[:, 5])
    return bool((xy & turns).any())


cos_yaw, sin_yaw = math.cos(origin[2]), math.sin(origin[2])
lost = done = over_budget = 0
voxels = []
start = time.time()
while done < trials:
    r, c = region_free[rng.randrange(len(region_free))]
    u, v = (c + rng.random()) * res, (H - 1 - r + rng.random()) * res
    x, y_ = origin[0] + cos_yaw * u - sin_yaw * v, origin[1] + sin_yaw * u + cos_yaw * v
    theta = rng.uniform(-math.pi, math.pi)
    moves = rng.random() >= 0.7
    options = {}
    if errors:
        options = {'relative_tolerance': rng.choice([0.0, rng.uniform(0, 0.02)]),
                   'motion_tolerance_xy': rng.choice([0.0, rng.uniform(0, 0.05)]),
                   'motion_tolerance_theta': rng.choice([0.0, rng.uniform(0, 0.02)]),
                   'max_outliers': rng.choice([0, 0, 1])}
        outlier = rng.randrange(6) if options['max_outliers'] else -1
    readings = []
    for k in range(6):
        motion = (0.1 * k * rng.choice([0, 1]) if moves else 0.0, 0.0, k * math.pi / 4)
        made = motion
        if errors and k > 0:  # the move made, off the nominal one by less than the tolerances
            off, turn = 0.999 * options['motion_tolerance_xy'] * math.sqrt(rng.random()), rng.uniform(-math.pi, math.pi)
            made = (motion[0] + off * math.cos(turn), motion[1] + off * math.sin(turn),
                    motion[2] + 0.999 * rng.uniform(-1, 1) * options['motion_tolerance_theta'])
        h = world.predict(x, y_, theta, *made)
        if not (h <= 50):  # NaN: the pose (or the moved sensor) is outside the world
            break
        eps = 0.01 + (0.999 * options['relative_tolerance'] * h if errors else 0.0)
        d = max(0.0, h + rng.uniform(-eps, eps))
        if errors and k == outlier:
            d = rng.uniform(0, 8)
        readings.append(fdml.Measurement(dx=motion[0], dy=motion[1], dtheta=motion[2], distance=d))
    if len(readings) < 6:
        continue
    result = grid.localize(readings, resolution=256, tolerance=0.01, **options)
    done += 1
    voxels.append(sum(result.voxels))
    if result.status == 'budget_exceeded':
        over_budget += 1
    elif not in_cloud(np.array(result.cloud).reshape(-1, 6), x, y_, theta):
        lost += 1
        print('LOST', src, seed, 'truth', x, y_, theta, 'status', result.status, 'voxels', voxels[-1], options, flush=True)
        with open(f'lost_{os.path.basename(src)}_{seed}_{done}.json', 'w') as f:
            json.dump({'truth': [x, y_, theta], 'tolerance': 0.01, 'options': options,
                       'measurements': [{'distance': m.distance, 'motion': list(m.motion)} for m in readings]}, f)
print(src, 'seed', seed, 'trials', done, 'lost', lost, 'budget_exceeded', over_budget,
      'median voxels', sorted(voxels)[len(voxels) // 2], 'time %.0f s' % (time.time() - start))
for f in [tmp + '.pgm', tmp + '.yaml', gy]:
    os.remove(f)
os.rmdir(os.path.dirname(tmp))
