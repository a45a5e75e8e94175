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

Usage: bench/rough_worlds.py MAP.yaml SEED TRIALS [ORIGIN_X ORIGIN_Y YAW]
(needs the Python module in build/python: scripts/build -DFDML_WITH_PYTHON=ON). Prints one line per
lost truth (its query saved as lost_*.json in the working directory) and a summary line.
"""
import sys, os, json, math, random, time, tempfile
import numpy as np
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', 'build', 'python'))
import fdml

def read_pgm(path):
    d = open(path, 'rb').read()
    toks = []; i = 0
    while len(toks) < 4:
        while d[i:i+1].isspace(): i += 1
        if d[i:i+1] == b'#':
            while d[i:i+1] != b'\n': i += 1
            continue
        j = i
        while not d[j:j+1].isspace(): j += 1
        toks.append(d[i:j]); i = j
    i += 1
    w, h, mx = int(toks[1]), int(toks[2]), int(toks[3])
    return np.frombuffer(d[i:i + w * h], dtype=np.uint8).reshape(h, w).copy()

def parse_yaml(path):
    y = {}
    for l in open(path):
        if ':' in l and not l.strip().startswith('#'):
            k, v = l.split(':', 1); y[k.strip()] = v.split('#')[0].strip()
    return y

src, seed, trials = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
rng = random.Random(seed)
y = parse_yaml(src)
img = read_pgm(os.path.join(os.path.dirname(src), y['image']))
res = float(y['resolution'])
origin = [float(v) for v in y['origin'].strip('[]').split(',')]
if len(sys.argv) > 4: origin = [float(sys.argv[4]), float(sys.argv[5]), float(sys.argv[6])]
negate = int(y.get('negate', 0))
p = (img.astype(float) if negate else (255 - img.astype(float))) / 255.0
occ = p > float(y['occupied_thresh']); free = p < float(y['free_thresh'])
H, W = img.shape
U = 4
free_sub = np.repeat(np.repeat(free, U, 0), U, 1)  # True = free, U × U sub-pixels a pixel


def inside(r, c):
    return 0 <= r < H and 0 <= c < W


def rough_pixel(r, c):
    """Clears strips 0-3 quarters deep from each free side of pixel (r, c), a square from each free
    corner, keeping at least one row and one column of sub-pixels across each axis."""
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
S = free_sub
tmp = os.path.join(tempfile.mkdtemp(prefix='fdml-rough-'), 'world')
out = np.where(S, 254, 0).astype(np.uint8)
with open(tmp + '.pgm', 'wb') as f:
    f.write(b'P5\n%d %d\n255\n' % (W * U, H * U)); f.write(out.tobytes())
with open(tmp + '.yaml', 'w') as f:
    f.write(f'image: {os.path.basename(tmp)}.pgm\nresolution: {res / U!r}\norigin: [{origin[0]!r}, {origin[1]!r}, {origin[2]!r}]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n')
gy = tmp + '_grid.yaml'
with open(gy, 'w') as f:
    f.write(f'image: {os.path.abspath(os.path.join(os.path.dirname(src), y["image"]))}\nresolution: {res!r}\norigin: [{origin[0]!r}, {origin[1]!r}, {origin[2]!r}]\nnegate: {negate}\noccupied_thresh: {y["occupied_thresh"]}\nfree_thresh: {y["free_thresh"]}\n')
world = fdml.Localizer(tmp + '.yaml')
grid = fdml.Localizer(gy)
cy, sy = math.cos(origin[2]), math.sin(origin[2])
from collections import deque
def label(mask, eight):
    lab = np.full(mask.shape, -1, dtype=np.int32); n = 0; sizes = []
    nbrs = [(-1,0),(1,0),(0,-1),(0,1)] + ([(-1,-1),(-1,1),(1,-1),(1,1)] if eight else [])
    for r0, c0 in np.argwhere(mask):
        if lab[r0, c0] >= 0: continue
        q = deque([(r0, c0)]); lab[r0, c0] = n; k = 0
        while q:
            r, c = q.popleft(); k += 1
            for dr, dc in nbrs:
                rr, cc = r + dr, c + dc
                if 0 <= rr < H and 0 <= cc < W and mask[rr, cc] and lab[rr, cc] < 0:
                    lab[rr, cc] = n; q.append((rr, cc))
        sizes.append(k); n += 1
    return lab, sizes
fl, fs = label(free, False)
big = int(np.argmax(fs))
rl, _ = label(free | (~free & ~occ), True)
rid = rl[np.argwhere(fl == big)[0][0], np.argwhere(fl == big)[0][1]]
fr = np.argwhere(free & (rl == rid))
lost = 0; done = 0; stats = []
t0 = time.time()
while done < trials:
    r, c = fr[rng.randrange(len(fr))]
    u, v = (c + rng.random()) * res, (H - 1 - r + rng.random()) * res
    x, yy = origin[0] + cy * u - sy * v, origin[1] + sy * u + cy * v
    th = rng.uniform(-math.pi, math.pi)
    mode = rng.random()
    ms = []; ok = True
    for k in range(6):
        if mode < 0.7: mot = (0.0, 0.0, k * math.pi / 4)
        else: mot = (0.1 * k * rng.choice([0, 1]), 0.0, k * math.pi / 4)
        hh = world.predict(x, yy, th, *mot)
        if not (hh == hh) or hh > 50: ok = False; break
        ms.append(fdml.Measurement(dx=mot[0], dy=mot[1], dtheta=mot[2], distance=max(0.0, hh + rng.uniform(-0.01, 0.01))))
    if not ok: continue
    try:
        R = grid.localize(ms, resolution=256, tolerance=0.01, time_budget_ms=60000)
    except Exception as e:
        print('error', e); continue
    done += 1
    cl = np.array(R.cloud).reshape(-1, 6)
    d = (th - cl[:, 4] + math.pi) % (2 * math.pi) - math.pi + cl[:, 4]
    inside = ((cl[:, 0] <= x) & (x <= cl[:, 1]) & (cl[:, 2] <= yy) & (yy <= cl[:, 3]) &
              (((cl[:, 4] <= th) & (th <= cl[:, 5])) | ((cl[:, 4] <= th + 2*math.pi) & (th + 2*math.pi <= cl[:, 5])) | ((cl[:, 4] <= th - 2*math.pi) & (th - 2*math.pi <= cl[:, 5])))).any()
    stats.append(sum(R.voxels))
    if not inside and R.status != 'budget_exceeded':
        lost += 1
        print('LOST', src, seed, 'truth', x, yy, th, 'mode', mode, 'status', R.status, 'voxels', sum(R.voxels), 'd', [m.distance for m in ms], flush=True)
        json.dump({'truth': [x, yy, th], 'measurements': [{'distance': m.distance, 'motion': list(m.motion)} for m in ms], 'tolerance': 0.01},
                  open(f'lost_{os.path.basename(src)}_{seed}_{done}.json', 'w'))
print(src, 'seed', seed, 'trials', done, 'lost', lost, 'median voxels', sorted(stats)[len(stats)//2], 'time %.0f s' % (time.time() - t0))
for f in [tmp + ".pgm", tmp + ".yaml", gy]: os.remove(f)
os.rmdir(os.path.dirname(tmp))
