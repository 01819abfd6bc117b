"""Letters as real 3D glyphs: a font outline extruded into a mesh pybullet can load.

The font (DejaVu Sans Bold) ships inside matplotlib, so every machine renders the same
letters. Meshes are written once per machine into a cache keyed by their geometry.
"""

from __future__ import annotations

import hashlib
import os
from functools import lru_cache
from pathlib import Path

import numpy as np
import shapely
from matplotlib.font_manager import FontProperties
from matplotlib.textpath import TextPath
from shapely.geometry import Polygon

from seepp.core.files import atomic_path

FONT = FontProperties(family="DejaVu Sans", weight="bold")


def _rings_to_polygons(rings: list[np.ndarray]) -> list[Polygon]:
    """Even-odd nesting of closed outlines: a ring inside an odd number of others is a hole."""
    shapes = [Polygon(ring) for ring in rings if len(ring) >= 3]
    shapes = [s if s.is_valid else s.buffer(0) for s in shapes]
    depth = [sum(other.contains(s) for other in shapes if other is not s) for s in shapes]
    outers = [i for i, d in enumerate(depth) if d % 2 == 0]
    polygons = []
    for i in outers:
        holes = [shapes[j] for j, d in enumerate(depth) if d == depth[i] + 1 and shapes[i].contains(shapes[j])]
        polygon = shapes[i]
        for hole in holes:
            polygon = polygon.difference(hole)
        polygons.append(polygon)
    return polygons


@lru_cache(maxsize=None)
def glyph_outline(letter: str, height: float) -> shapely.MultiPolygon:
    """The letter's outline in metres, centred on its bounding box; cap height = `height`.

    One scale for all letters (from the cap height of "H"), so an I stays thinner than a W.
    """
    cap = TextPath((0, 0), "H", size=1.0, prop=FONT).get_extents().height
    path = TextPath((0, 0), letter, size=height / cap, prop=FONT)
    geometry = shapely.unary_union(_rings_to_polygons(path.to_polygons()))
    minx, miny, maxx, maxy = geometry.bounds
    geometry = shapely.affinity.translate(geometry, -(minx + maxx) / 2, -(miny + maxy) / 2)
    return shapely.MultiPolygon([geometry] if geometry.geom_type == "Polygon" else list(geometry.geoms))


def glyph_mesh_path(letter: str, height: float, thickness: float, cache_dir: Path | None = None) -> Path:
    """An OBJ file of the extruded glyph (base at z=0, top at z=thickness), made once."""
    cache_dir = Path(cache_dir or os.environ.get("SEEPP_CACHE", Path.home() / ".cache" / "seepp")) / "glyphs"
    key = hashlib.sha1(f"{FONT.get_name()}|{letter}|{height:.5f}|{thickness:.5f}".encode()).hexdigest()[:12]
    path = cache_dir / f"{letter}-{key}.obj"
    if not path.exists():
        import trimesh  # a second to import: only when a glyph is first made

        parts = [trimesh.creation.extrude_polygon(p, thickness) for p in glyph_outline(letter, height).geoms]
        mesh = trimesh.util.concatenate(parts)
        mesh.unmerge_vertices()  # a vertex per face corner: flat shading, crisp letter edges
        with atomic_path(path) as tmp:  # parallel workers may race to write the same glyph
            tmp.write_text(trimesh.exchange.obj.export_obj(mesh, include_normals=True))
    return path
