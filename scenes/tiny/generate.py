#!/usr/bin/env python3
"""Writes the tiny hand-derived scenes of penumbra (run once; the OBJ files are committed).
The counts each scene must give are derived in its .toml manifest and asserted in tests/tiny_scenes.rs."""

def sub(a, b): return tuple(x - y for x, y in zip(a, b))
def cross(a, b): return (a[1]*b[2]-a[2]*b[1], a[2]*b[0]-a[0]*b[2], a[0]*b[1]-a[1]*b[0])
def dot(a, b): return sum(x * y for x, y in zip(a, b))

class Obj:
    def __init__(self): self.v, self.groups = [], []
    def add(self, p): self.v.append(tuple(float(c) for c in p)); return len(self.v) - 1
    def facing(self, t, normal):
        n = cross(sub(self.v[t[1]], self.v[t[0]]), sub(self.v[t[2]], self.v[t[0]]))
        return t if dot(n, normal) > 0 else (t[0], t[2], t[1])
    def quad(self, ids, normal):
        a, b, c, d = ids
        return [self.facing((a, b, c), normal), self.facing((a, c, d), normal)]
    def write(self, name, header):
        with open(name + ".obj", "w") as f:
            f.write(header)
            for p in self.v: f.write("v %g %g %g\n" % p)
            for g, faces in self.groups:
                f.write("o %s\n" % g)
                for t in faces: f.write("f %s\n" % " ".join(str(i + 1) for i in t))

def square_light(o):
    # |x|, |z| <= 0.5 at y = 5, counter-clockwise seen from below (emits down).
    l = [o.add(p) for p in [(-0.5, 5, -0.5), (0.5, 5, -0.5), (0.5, 5, 0.5), (-0.5, 5, 0.5)]]
    n = cross(sub(o.v[l[1]], o.v[l[0]]), sub(o.v[l[2]], o.v[l[0]]))
    assert n[1] < 0
    o.groups.append(("light", [(l[0], l[1], l[2]), (l[0], l[2], l[3])]))

def floor(o, x1):
    # y = 0, x in [-10, x1], z in [-10, 10], facing up, diagonal from (-10,-10) to (x1,10)
    f = [o.add(p) for p in [(-10, 0, -10), (x1, 0, -10), (x1, 0, 10), (-10, 0, 10)]]
    o.groups.append(("floor", o.quad(f, (0, 1, 0))))

# box
o = Obj(); square_light(o); floor(o, 50)
c = {(x, y, z): o.add((x, y, z)) for x in (-1, 1) for y in (1, 3) for z in (-1, 1)}
cube = []
cube += o.quad([c[(1,1,-1)], c[(1,3,-1)], c[(1,3,1)], c[(1,1,1)]], (1, 0, 0))
cube += o.quad([c[(-1,1,-1)], c[(-1,3,-1)], c[(-1,3,1)], c[(-1,1,1)]], (-1, 0, 0))
cube += o.quad([c[(-1,3,-1)], c[(1,3,-1)], c[(1,3,1)], c[(-1,3,1)]], (0, 1, 0))
cube += o.quad([c[(-1,1,-1)], c[(1,1,-1)], c[(1,1,1)], c[(-1,1,1)]], (0, -1, 0))
cube += o.quad([c[(-1,1,1)], c[(1,1,1)], c[(1,3,1)], c[(-1,3,1)]], (0, 0, 1))
cube += o.quad([c[(-1,1,-1)], c[(1,1,-1)], c[(1,3,-1)], c[(-1,3,-1)]], (0, 0, -1))
o.groups.append(("box", cube))
o.write("box", "# penumbra tiny scene: cube [-1,1]x[1,3]x[-1,1] floating under a 1x1 square light at y=5 over a floor\n")

# panel
o = Obj(); square_light(o); floor(o, 50)
p = [o.add(q) for q in [(-1, 3, -1), (1, 3, -1), (1, 3, 1), (-1, 3, 1)]]
up = o.quad(p, (0, 1, 0))
o.groups.append(("panel_top", up))
o.groups.append(("panel_bottom", [(t[0], t[2], t[1]) for t in up]))
o.write("panel", "# penumbra tiny scene: double-sided 2x2 panel at y=3 (same vertices, both windings) under a square light\n")

# touch / coplanar: point light (0,4,0) given in the manifest
def point_scene(name, extra, header):
    o = Obj(); floor(o, 30)
    a, b, cc = o.add((1, 2, -1)), o.add((1, 2, 1)), o.add((3, 2, 0))
    o.groups.append(("t1", [o.facing((a, b, cc), (0, 1, 0))]))
    extra(o, a, b)
    o.write(name, header)
point_scene("touch", lambda o, a, b: o.groups.append(("fin", [(a, b, o.add((0.5, 3, 0)))])),
            "# penumbra tiny scene: triangle T1 at y=2; fin F=(a,b,d) in the plane of the light (0,4,0) and edge ab, on the light's side\n")
point_scene("coplanar", lambda o, a, b: o.groups.append(("g", [(o.add((1.5, 1, -0.5)), o.add((1.5, 1, 0.5)), o.add((1.75, 0.5, 0)))])),
            "# penumbra tiny scene: triangle T1 at y=2; face G in the plane of the light (0,4,0) and edge ab, beyond ab\n")

# evn_near / evn_far: one EVn event each (derivations in the manifests)
def evn_scene(name, tris, header):
    o = Obj()
    l = [o.add(p) for p in [(-1, 8, -1), (1, 8, -1), (1, 8, 1), (-1, 8, 1)]]
    o.groups.append(("light", [o.facing((l[0], l[1], l[2]), (0, -1, 0)), o.facing((l[0], l[2], l[3]), (0, -1, 0))]))
    f = [o.add(p) for p in [(-6000, 0, -6000), (6000, 0, -6000), (0, 0, 6000)]]
    o.groups.append(("floor", [o.facing(tuple(f), (0, 1, 0))]))
    for g, t in tris:
        ids = [o.add(p) for p in t]
        o.groups.append((g, [o.facing(tuple(ids), (0, 1, 0))]))
    o.write(name, header)
evn_scene("evn_near", [("upper", [(0.2, 6, -3), (0.2, 6, 3), (3, 6, 0)]), ("lower", [(0, 3, 0), (-3, 3, -1), (-3, 3, 1)])],
          "# penumbra tiny scene: EVn with the edge nearer the light (upper edge x=0.2,y=6; lower vertex (0,3,0))\n")
evn_scene("evn_far", [("upper", [(0, 6, 0), (-3, 6, -1), (-3, 6, 1)]), ("lower", [(0.3, 3, -3), (0.3, 3, 3), (3, 3, 0)])],
          "# penumbra tiny scene: EVn with the vertex nearer the light (upper vertex (0,6,0); lower edge x=0.3,y=3)\n")
