#!/usr/bin/env python3
"""Draws data/maps/lab_lidar.poly into a map_server occupancy grid (data/maps/lab_occupancy.{pgm,yaml}).

5 cm pixels: free (254) where the pixel centre is inside the lab and more than `band` from every
wall, unknown (205) within `band` of a wall, occupied (0) elsewhere. Every pixel a wall crosses has
its centre within 3.6 cm of it, so the lab polygon lies inside the unknown band.
Run with Debian's /usr/bin/python3 (numpy)."""
import numpy as np, pathlib

root = pathlib.Path(__file__).resolve().parent.parent / "data" / "maps"
ring = np.loadtxt(root / "lab_lidar.poly", comments="#")
res, band, margin = 0.05, 0.075, 0.30
x0, y0 = ring.min(0) - margin
w, h = (np.ceil((ring.max(0) + margin - ring.min(0) + margin) / res)).astype(int)
cx = x0 + (np.arange(w) + 0.5) * res
cy = y0 + (np.arange(h) + 0.5) * res
X, Y = np.meshgrid(cx, cy)  # row j = y index from the bottom
a, b = ring, np.roll(ring, -1, axis=0)
dist = np.full(X.shape, np.inf)
inside = np.zeros(X.shape, bool)
for (ax, ay), (bx, by) in zip(a, b):
    ex, ey = bx - ax, by - ay
    t = np.clip(((X - ax) * ex + (Y - ay) * ey) / (ex * ex + ey * ey), 0, 1)
    dist = np.minimum(dist, np.hypot(X - ax - t * ex, Y - ay - t * ey))
    crosses = (ay > Y) != (by > Y)
    xc = ax + (Y - ay) * ex / np.where(ey == 0, 1, ey)
    inside ^= crosses & (X < xc)
img = np.where(dist <= band, 205, np.where(inside, 254, 0)).astype(np.uint8)[::-1]  # top row = largest y
with open(root / "lab_occupancy.pgm", "wb") as f:
    f.write(b"P5\n# lab_lidar.poly drawn at 5 cm/pixel by scripts/make-lab-occupancy.py\n%d %d\n255\n" % (w, h))
    f.write(img.tobytes())
(root / "lab_occupancy.yaml").write_text(
    "# lab_lidar.poly as a ROS map_server occupancy grid, with unknown pixels along the walls\n"
    f"image: lab_occupancy.pgm\nresolution: {res}\norigin: [{x0:.6f}, {y0:.6f}, 0.0]\n"
    "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\nmode: trinary\n")
print(f"{w} x {h} pixels, free {np.sum(img == 254)}, unknown {np.sum(img == 205)}, occupied {np.sum(img == 0)}")
