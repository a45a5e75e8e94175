"""Localize in the bundled lab scene from six simulated readings, and look at the answer."""
import math
import os

import numpy as np

import fdml

here = os.path.dirname(os.path.abspath(__file__))
ws = fdml.Workspace.load(os.path.join(here, "..", "..", "data", "maps", "lab_lidar.poly"))
loc = fdml.Localizer(ws)

truth = (0.8825, 0.3716, -1.5744)
# Readings as a (k, 4) array [dx, dy, dtheta, distance]: turn 45 degrees between readings.
rows = [[0.0, 0.0, i * math.pi / 4, loc.predict(*truth, 0.0, 0.0, i * math.pi / 4)] for i in range(6)]
result = loc.localize(np.array(rows), resolution=200, tolerance=0.002)

print(result)
for (x, y, th), loss, box in zip(result.estimates, result.losses, result.boxes):
    print(f"estimate x={x:.4f} y={y:.4f} theta={th:+.4f} loss={loss:.2g} certified box x[{box[0]:.3f}, {box[1]:.3f}]")
cloud = result.cloud  # (N, 6) voxel bounds
print(f"{len(cloud)} voxels, truth error {math.dist(result.estimates[0, :2], truth[:2]):.4f} m")
