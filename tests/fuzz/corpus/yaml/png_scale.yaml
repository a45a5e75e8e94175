image: tiny.png
resolution: 0.1
origin: [0, 0, 0.5]
negate: 1
occupied_thresh: 0.9
free_thresh: 0.1
mode: scale
