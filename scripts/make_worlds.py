#!/usr/bin/python3
"""Draws the simulator's worlds into bags/worlds/ as map_server YAML + PGM.

The worlds are data the project ships; this script is how they were made and
regenerates them bit for bit: python3 scripts/make_worlds.py bags/worlds
  office: a 30 m x 20 m floor - a ring corridor around a block of rooms, a
          cross corridor that splits the ring into two loops, rooms with doors
          and some furniture.
  hall:   a 36 m x 24 m open hall with pillars and rows of shelves.

With --bench DIR it draws the robustness benchmark's larger worlds instead
(too large to ship; make bench-robust draws them into out/bench/worlds):
  atrium:   a 90 m x 60 m open hall with columns, counters and a courtyard
            block, for a long-range lidar (the benchmark uses 80 m).
  corridor: a 60 m x 2.2 m corridor with a door recess every 4 m.
  campus:   160 m x 100 m: three buildings with ring corridors, joined by
            paths across open ground with lamp posts and a few trees.
"""
import os
import sys

RESOLUTION = 0.05
FREE, WALL = 254, 0
WALL_M = 0.10


class Canvas:
    def __init__(self, width_m, height_m, resolution=RESOLUTION):
        self.resolution = resolution
        self.wall_m = max(WALL_M, 2 * resolution)  # at least two cells thick
        self.w = int(round(width_m / resolution))
        self.h = int(round(height_m / resolution))
        self.pixels = bytearray([FREE]) * (self.w * self.h)

    def _cell(self, v):
        return int(round(v / self.resolution))

    def fill(self, x0, y0, x1, y1, value=WALL):
        """Fills the world rectangle [x0,x1] x [y0,y1] (metres, y up)."""
        c0, c1 = sorted((self._cell(x0), self._cell(x1)))
        r0, r1 = sorted((self._cell(y0), self._cell(y1)))
        c0, c1 = max(c0, 0), min(c1, self.w)
        if c1 <= c0:
            return
        for r in range(max(r0, 0), min(r1, self.h)):
            row = self.h - 1 - r
            self.pixels[row * self.w + c0:row * self.w + c1] = bytes([value]) * (c1 - c0)

    def hwall(self, y, x0, x1, doors=()):
        """A horizontal wall at y from x0 to x1, with 1 m door gaps centred at `doors`."""
        self._wall(x0, x1, doors, lambda a, b: self.fill(a, y - self.wall_m / 2, b, y + self.wall_m / 2))

    def vwall(self, x, y0, y1, doors=()):
        self._wall(y0, y1, doors, lambda a, b: self.fill(x - self.wall_m / 2, a, x + self.wall_m / 2, b))

    @staticmethod
    def _wall(a0, a1, doors, draw):
        cuts = sorted((d - 0.5, d + 0.5) for d in doors)
        start = a0
        for lo, hi in cuts:
            if lo > start:
                draw(start, lo)
            start = max(start, hi)
        if start < a1:
            draw(start, a1)

    def box(self, x0, y0, x1, y1):
        self.fill(x0, y0, x1, y1)

    def save(self, folder, name):
        pgm = os.path.join(folder, name + ".pgm")
        with open(pgm, "wb") as f:
            f.write(b"P5\n%d %d\n255\n" % (self.w, self.h))
            f.write(bytes(self.pixels))
        with open(os.path.join(folder, name + ".yaml"), "w") as f:
            f.write("image: %s.pgm\nresolution: %.2f\norigin: [0.0, 0.0, 0.0]\n"
                    "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n" % (name, self.resolution))


def office():
    c = Canvas(30.0, 20.0)
    # Outer walls.
    c.hwall(0.05, 0, 30)
    c.hwall(19.95, 0, 30)
    c.vwall(0.05, 0, 20)
    c.vwall(29.95, 0, 20)
    # Ring corridor: between the outer ring wall [4,26]x[4,16] and the
    # inner block [6,24]x[6,14]; 2 m wide.
    c.hwall(4, 4, 26, doors=(7, 12, 18, 23))
    c.hwall(16, 4, 26, doors=(7, 13, 17, 23))
    c.vwall(4, 4, 16, doors=(10,))
    c.vwall(26, 4, 16, doors=(8, 12))
    # Inner block with a cross corridor x in [14, 16] joining the ring's
    # long sides: two loops.
    c.hwall(6, 6, 14, doors=(10,))
    c.hwall(6, 16, 24, doors=(20,))
    c.hwall(14, 6, 14, doors=(8,))
    c.hwall(14, 16, 24, doors=(22,))
    c.vwall(6, 6, 14)
    c.vwall(24, 6, 14)
    c.vwall(14, 6, 14, doors=(12,))
    c.vwall(16, 6, 14, doors=(9,))
    # Rooms around the ring: walls from the outer wall to the ring wall.
    for x in (10, 15, 20):
        c.vwall(x, 0, 4)
        c.vwall(x, 16, 20)
    c.hwall(10, 0, 4)
    c.hwall(10, 26, 30)
    # Furniture: desks, cabinets, a meeting table, a column in the ring.
    for x0, y0, x1, y1 in [(1, 1, 2.5, 1.8), (6, 1, 7.5, 2), (11, 2.5, 13, 3.2), (17, 1, 18, 3),
                           (22, 1, 24, 1.8), (27, 1, 29, 2), (1, 12, 1.8, 14), (1, 17, 3, 18.5),
                           (11, 17.5, 12.5, 19), (21, 18, 24, 19), (27.5, 14, 29, 15), (27, 5, 28, 7),
                           (8, 9, 12, 11), (18, 8, 19, 12), (21, 10.5, 22.5, 12.5),
                           (25.5, 10.5, 25.9, 10.9), (4.2, 7.5, 4.6, 7.9)]:
        c.box(x0, y0, x1, y1)
    return c


def hall():
    c = Canvas(36.0, 24.0)
    c.hwall(0.05, 0, 36)
    c.hwall(23.95, 0, 36, doors=(18,))
    c.vwall(0.05, 0, 24)
    c.vwall(35.95, 0, 24)
    # Pillars on a 8 m x 6 m grid.
    for x in (8, 16, 24, 32):
        for y in (6, 12, 18):
            c.box(x - 0.25, y - 0.25, x + 0.25, y + 0.25)
    # Rows of shelves in the east part, a loading bay and some crates.
    for y in (3, 9, 15):
        c.box(26.5, y - 0.4, 30.5, y + 0.4)
    c.box(0.1, 20, 4, 20.2)
    c.box(4, 20, 4.2, 23.9)
    for x0, y0, x1, y1 in [(3, 3, 4.2, 4.2), (11, 14, 12, 16), (19, 2, 21, 2.8), (13, 20.5, 14.5, 21.5),
                           (5, 9, 5.8, 9.8), (21, 15, 22.2, 15.6)]:
        c.box(x0, y0, x1, y1)
    return c


def atrium():
    c = Canvas(90.0, 60.0, 0.1)
    c.hwall(0.1, 0, 90, doors=(45,))
    c.hwall(59.9, 0, 90)
    c.vwall(0.1, 0, 60)
    c.vwall(89.9, 0, 60, doors=(30,))
    # Columns on a 15 m x 12 m grid, leaving the middle open.
    for x in (15, 30, 45, 60, 75):
        for y in (12, 24, 36, 48):
            if 28 <= x <= 62 and 20 <= y <= 40:
                continue
            c.box(x - 0.4, y - 0.4, x + 0.4, y + 0.4)
    # A courtyard block in the middle, with a glass-less gap on its south side.
    c.hwall(26, 36, 54, doors=(45,))
    c.hwall(34, 36, 54)
    c.vwall(36, 26, 34)
    c.vwall(54, 26, 34)
    # Counters, benches, a kiosk and a stair core.
    for x0, y0, x1, y1 in [(5, 5, 10, 6), (78, 50, 86, 51), (20, 50, 21, 55), (64, 2, 68, 5),
                           (8, 40, 9, 44), (82, 14, 86, 15), (48, 52, 52, 56), (40, 4, 42, 5)]:
        c.box(x0, y0, x1, y1)
    return c


def corridor():
    c = Canvas(62.0, 6.0)
    y0, y1 = 2.0, 4.2  # the corridor's walls
    recesses = [(x, x % 8 == 5) for x in range(5, 58, 4)]  # every 4 m, alternating sides
    c.hwall(y0, 1, 61, doors=[x for x, north in recesses if not north])
    c.hwall(y1, 1, 61, doors=[x for x, north in recesses if north])
    c.vwall(1, y0, y1)
    c.vwall(61, y0, y1)
    # A door recess: 1 m wide, 0.4 m deep, the door at its back.
    for x, north in recesses:
        if north:
            c.vwall(x - 0.5, y1, y1 + 0.4)
            c.vwall(x + 0.5, y1, y1 + 0.4)
            c.hwall(y1 + 0.4, x - 0.55, x + 0.55)
        else:
            c.vwall(x - 0.5, y0 - 0.4, y0)
            c.vwall(x + 0.5, y0 - 0.4, y0)
            c.hwall(y0 - 0.4, x - 0.55, x + 0.55)
    # A fire extinguisher and a bench.
    c.box(23.0, y1 - 0.2, 23.3, y1)
    c.box(40.0, y0, 41.5, y0 + 0.4)
    return c


def building(c, x, y, doors):
    """A 30 m x 20 m building at (x, y): a ring corridor round a block of
    rooms, outer doors at `doors` (side, offset) and furniture."""
    outer = [(x, y), (x + 30, y + 20)]
    c.hwall(y, x, x + 30, doors=[x + d for s, d in doors if s == "s"])
    c.hwall(y + 20, x, x + 30, doors=[x + d for s, d in doors if s == "n"])
    c.vwall(x, y, y + 20, doors=[y + d for s, d in doors if s == "w"])
    c.vwall(x + 30, y, y + 20, doors=[y + d for s, d in doors if s == "e"])
    # Rooms along the outer walls, open to the ring through doors.
    c.hwall(y + 4, x + 4, x + 26, doors=(x + 8, x + 15, x + 22))
    c.hwall(y + 16, x + 4, x + 26, doors=(x + 9, x + 21))
    c.vwall(x + 4, y + 4, y + 16, doors=(y + 10,))
    c.vwall(x + 26, y + 4, y + 16, doors=(y + 7,))
    for k in (11, 19):
        c.vwall(x + k, y, y + 4)
        c.vwall(x + k, y + 16, y + 20)
    # The inner block.
    c.hwall(y + 6, x + 6, x + 24, doors=(x + 12,))
    c.hwall(y + 14, x + 6, x + 24)
    c.vwall(x + 6, y + 6, y + 14)
    c.vwall(x + 24, y + 6, y + 14, doors=(y + 10,))
    for x0, y0, x1, y1 in [(8, 8, 11, 10), (17, 11, 19, 13), (1, 1, 2.5, 2), (27, 17, 29, 18.5), (13, 17.5, 15, 19)]:
        c.box(x + x0, y + y0, x + x1, y + y1)
    return outer


def campus():
    c = Canvas(160.0, 100.0, 0.1)
    # Three buildings; their outer doors face the paths.
    building(c, 10, 10, [("e", 10), ("n", 15)])
    building(c, 110, 15, [("w", 8), ("n", 12)])
    building(c, 60, 65, [("s", 10), ("w", 10), ("e", 10)])
    # Lamp posts along the paths and a few trees (round-ish blocks).
    for k in range(8):
        x = 44 + 8 * k
        c.box(x - 0.15, 18.5 - 0.15, x + 0.15, 18.5 + 0.15)
        c.box(x - 0.15, 25.5 - 0.15, x + 0.15, 25.5 + 0.15)
    for x, y, r in [(30, 45, 1.0), (50, 50, 0.8), (104, 52, 1.2), (130, 60, 0.9), (95, 40, 0.6), (20, 70, 1.0),
                    (140, 85, 1.0), (75, 45, 0.7)]:
        c.box(x - r, y - r, x + r, y + r)
    # A low wall along a car park, a bus shelter, benches.
    c.hwall(58, 100, 140)
    c.box(92, 28, 96, 28.3)
    c.box(92, 28, 92.3, 30)
    c.box(52, 40, 54, 40.4)
    c.box(118, 45, 120, 45.4)
    return c


def main():
    args = sys.argv[1:]
    if args and args[0] == "--bench":
        folder = args[1] if len(args) > 1 else "out/bench/worlds"
        os.makedirs(folder, exist_ok=True)
        atrium().save(folder, "atrium")
        corridor().save(folder, "corridor")
        campus().save(folder, "campus")
        print("benchmark worlds written to", folder)
        return
    folder = args[0] if args else "bags/worlds"
    os.makedirs(folder, exist_ok=True)
    office().save(folder, "office")
    hall().save(folder, "hall")
    print("worlds written to", folder)


if __name__ == "__main__":
    main()
