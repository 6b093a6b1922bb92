#!/usr/bin/python3
"""Draws the simulator's worlds into bags/worlds/ as map_server YAML + PGM.

The worlds are data the project ships; this script is how they were made and
regenerates them bit for bit: python3 scripts/make_worlds.py bags/worlds
  office: a 30 m x 20 m floor - a ring corridor around a block of rooms, a
          cross corridor that splits the ring into two loops, rooms with doors
          and some furniture.
  hall:   a 36 m x 24 m open hall with pillars and rows of shelves.
"""
import os
import sys

RESOLUTION = 0.05
FREE, WALL = 254, 0
WALL_M = 0.10


class Canvas:
    def __init__(self, width_m, height_m):
        self.w = int(round(width_m / RESOLUTION))
        self.h = int(round(height_m / RESOLUTION))
        self.pixels = bytearray([FREE]) * (self.w * self.h)

    def _cell(self, v):
        return int(round(v / RESOLUTION))

    def fill(self, x0, y0, x1, y1, value=WALL):
        """Fills the world rectangle [x0,x1] x [y0,y1] (metres, y up)."""
        c0, c1 = sorted((self._cell(x0), self._cell(x1)))
        r0, r1 = sorted((self._cell(y0), self._cell(y1)))
        for r in range(max(r0, 0), min(r1, self.h)):
            row = self.h - 1 - r
            for c in range(max(c0, 0), min(c1, self.w)):
                self.pixels[row * self.w + c] = value

    def hwall(self, y, x0, x1, doors=()):
        """A horizontal wall at y from x0 to x1, with 1 m door gaps centred at `doors`."""
        self._wall(x0, x1, doors, lambda a, b: self.fill(a, y - WALL_M / 2, b, y + WALL_M / 2))

    def vwall(self, x, y0, y1, doors=()):
        self._wall(y0, y1, doors, lambda a, b: self.fill(x - WALL_M / 2, a, x + WALL_M / 2, b))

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
                    "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n" % (name, RESOLUTION))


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


def main():
    folder = sys.argv[1] if len(sys.argv) > 1 else "bags/worlds"
    os.makedirs(folder, exist_ok=True)
    office().save(folder, "office")
    hall().save(folder, "hall")
    print("worlds written to", folder)


if __name__ == "__main__":
    main()
