"""Map images: map_server PGM/YAML pairs read into arrays, and how well a
map agrees with the simulated world it was made in (the figure of
bench_flock_sim's table, docs/benchmarks.md)."""
import math
import os

import numpy as np
import yaml

UNKNOWN = 205  # map_server's grey
WALL_TOLERANCE_PX = 2  # a map wall within this many world pixels of a world wall agrees


def read_pgm(path):
    """A binary PGM (P5, 8 bit) as a (rows, cols) uint8 array, top row first."""
    data = open(path, "rb").read()
    fields, i = [], 0
    while len(fields) < 4:
        while data[i:i + 1].isspace():
            i += 1
        if data[i:i + 1] == b"#":
            while data[i:i + 1] != b"\n":
                i += 1
            continue
        j = i
        while not data[j:j + 1].isspace():
            j += 1
        fields.append(data[i:j])
        i = j
    if fields[0] != b"P5" or int(fields[3]) > 255:
        raise ValueError("%s: not an 8-bit binary PGM" % path)
    w, h = int(fields[1]), int(fields[2])
    pixels = data[i + 1:i + 1 + w * h]
    if len(pixels) != w * h:
        raise ValueError("%s: %d pixels, the header says %d x %d" % (path, len(pixels), w, h))
    return np.frombuffer(pixels, dtype=np.uint8).reshape(h, w)


def load_map(yaml_path):
    """The image and the metadata (resolution, origin) of a map_server map."""
    meta = yaml.safe_load(open(yaml_path))
    return read_pgm(os.path.join(os.path.dirname(yaml_path), meta["image"])), meta


def agreement(map_yaml, world_yaml, map_in_world):
    """Share of the map's known cells that agree with the world: a wall cell
    within WALL_TOLERANCE_PX world pixels of a world wall, a free cell not on
    a world wall. map_in_world: (x, y, yaw) of the map frame in the world."""
    m, meta = load_map(map_yaml)
    w, wmeta = load_map(world_yaml)
    walls = w < 128
    near = walls.copy()
    for dy in range(-WALL_TOLERANCE_PX, WALL_TOLERANCE_PX + 1):
        for dx in range(-WALL_TOLERANCE_PX, WALL_TOLERANCE_PX + 1):
            near |= np.roll(np.roll(walls, dy, 0), dx, 1)
    h = m.shape[0]
    rows, cols = np.nonzero(m != UNKNOWN)
    x = meta["origin"][0] + (cols + 0.5) * meta["resolution"]
    y = meta["origin"][1] + (h - 1 - rows + 0.5) * meta["resolution"]
    c, s = math.cos(map_in_world[2]), math.sin(map_in_world[2])
    wx = map_in_world[0] + c * x - s * y
    wy = map_in_world[1] + s * x + c * y
    res = wmeta["resolution"]
    wc = np.floor((wx - wmeta["origin"][0]) / res).astype(int)
    wr = w.shape[0] - 1 - np.floor((wy - wmeta["origin"][1]) / res).astype(int)
    inside = (wc >= 0) & (wr >= 0) & (wc < w.shape[1]) & (wr < w.shape[0])
    occupied = m[rows, cols] == 0
    ok = np.zeros(len(rows), dtype=bool)
    ok[inside & occupied] = near[wr[inside & occupied], wc[inside & occupied]]
    ok[inside & ~occupied] = ~walls[wr[inside & ~occupied], wc[inside & ~occupied]]
    return float(ok.mean()) if len(ok) else 0.0
