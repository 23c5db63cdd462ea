"""Write the ASCII STL meshes of the example robot (my_robot_description/meshes/*.stl).

The meshes are committed; this script shows how they were made and rewrites them:

    python examples/my_robot/make_meshes.py

Sizes in metres, in each link's frame (URDF convention: x along the link for the arm links).
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from pathlib import Path

MESH_DIR = Path(__file__).resolve().parent / "my_robot_description" / "meshes"

Triangle = tuple[tuple[float, float, float], ...]


def box(lower: Sequence[float], upper: Sequence[float]) -> Iterator[Triangle]:
    """The 12 triangles of the box [lower, upper] [m], counter-clockwise seen from outside."""
    x0, y0, z0 = lower
    x1, y1, z1 = upper
    corners = [(x, y, z) for z in (z0, z1) for y in (y0, y1) for x in (x0, x1)]
    faces = [  # corner indices (bit 0: x, bit 1: y, bit 2: z), outward normals
        (0, 2, 3, 1),  # z = z0
        (4, 5, 7, 6),  # z = z1
        (0, 1, 5, 4),  # y = y0
        (2, 6, 7, 3),  # y = y1
        (0, 4, 6, 2),  # x = x0
        (1, 3, 7, 5),  # x = x1
    ]
    for a, b, c, d in faces:
        yield corners[a], corners[b], corners[c]
        yield corners[a], corners[c], corners[d]


def cylinder(radius: float, z0: float, z1: float, segments: int = 24) -> Iterator[Triangle]:
    """A closed cylinder about z from z0 to z1 [m], radius [m], as 4 × segments triangles."""
    ring = [
        (
            radius * math.cos(2 * math.pi * k / segments),
            radius * math.sin(2 * math.pi * k / segments),
        )
        for k in range(segments)
    ]
    for k in range(segments):
        (xa, ya), (xb, yb) = ring[k], ring[(k + 1) % segments]
        yield (0.0, 0.0, z0), (xb, yb, z0), (xa, ya, z0)  # bottom cap, normal −z
        yield (0.0, 0.0, z1), (xa, ya, z1), (xb, yb, z1)  # top cap, normal +z
        yield (xa, ya, z0), (xb, yb, z0), (xb, yb, z1)  # side
        yield (xa, ya, z0), (xb, yb, z1), (xa, ya, z1)


def _normal(tri: Triangle) -> tuple[float, float, float]:
    (ax, ay, az), (bx, by, bz), (cx, cy, cz) = tri
    u, v = (bx - ax, by - ay, bz - az), (cx - ax, cy - ay, cz - az)
    n = (u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0])
    norm = math.sqrt(sum(c * c for c in n)) or 1.0
    return (n[0] / norm, n[1] / norm, n[2] / norm)


def write_stl(path: Path, name: str, triangles: Iterator[Triangle]) -> Path:
    """Write ``triangles`` as an ASCII STL solid called ``name``."""
    lines = [f"solid {name}"]
    for tri in triangles:
        lines.append("  facet normal {:.6g} {:.6g} {:.6g}".format(*_normal(tri)))
        lines.append("    outer loop")
        lines += ["      vertex {:.6g} {:.6g} {:.6g}".format(*p) for p in tri]
        lines += ["    endloop", "  endfacet"]
    lines.append(f"endsolid {name}")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")
    return path


def main() -> list[Path]:
    return [
        write_stl(MESH_DIR / "base.stl", "base", cylinder(0.08, 0.0, 0.1)),
        write_stl(
            MESH_DIR / "upper_arm.stl", "upper_arm", box((0, -0.03, -0.03), (0.35, 0.03, 0.03))
        ),
        write_stl(MESH_DIR / "forearm.stl", "forearm", box((0, -0.02, -0.02), (0.3, 0.02, 0.02))),
    ]


if __name__ == "__main__":
    for written in main():
        print(f"wrote {written} ({written.stat().st_size} bytes)")
