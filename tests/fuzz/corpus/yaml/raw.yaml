image: tiny.pgm
resolution: 1
origin: [1e3, -1e3, 0]
negate: false
occupied_thresh: 0.5
free_thresh: 0.5
mode: raw
