"""Packings from other tools: grains as polygons in a WKT, GeoJSON or CSV file (docs/config.md,
``packing.source: file``).

- WKT (``.wkt``): one ``POLYGON`` a line; blank lines and lines starting with ``#`` are skipped,
  except ``# bbox: xmin ymin xmax ymax``, which gives the box. Grain k is line k's polygon.
- GeoJSON (``.geojson``, ``.json``): a FeatureCollection of Polygon features (or a bare
  Polygon / GeometryCollection); its ``bbox`` member ``[xmin, ymin, xmax, ymax]`` gives the box.
  A feature is named by its ``id``, else its ``properties.name``, else its index.
- CSV (``.csv``): a header with the columns ``grain,x,y``, then one row per vertex, a grain's
  vertices in boundary order on consecutive rows; the rows of grain ``bbox`` give two opposite
  corners of the box.

Without a box the grains' bounding box is taken. Shapes are only read here; their checks are
the pack stage's (stages.sources).
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import shapely
from shapely.errors import GEOSException

from granfrac.errors import InputFileError

BOX_NAME = "bbox"


@dataclass
class PolygonFile:
    """The grains of a packing file: ``names[k]`` says where grain k is in the file (for error
    messages), ``polygons[k]`` its shapely geometry as read; ``box`` (xmin, ymin, xmax, ymax)
    or None when the file gives none."""

    path: Path
    names: list[str]
    polygons: list
    box: tuple[float, float, float, float] | None


def read_polygons(path: str | Path) -> PolygonFile:
    """Read a packing file by its suffix; InputFileError (naming the file and the place) if it
    cannot be read or parsed."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        problem = ("no such packing file (packing.file)" if isinstance(err, FileNotFoundError)
                   else f"cannot read the packing file ({err})")
        raise InputFileError(f"{path}: {problem}") from None
    suffix = path.suffix.lower()
    reader = {".wkt": _read_wkt, ".geojson": _read_geojson, ".json": _read_geojson,
              ".csv": _read_csv}.get(suffix)
    if reader is None:
        raise InputFileError(f"{path}: unknown packing file type {suffix!r}: expected .wkt, "
                             f".geojson, .json or .csv")
    names, polygons, box = reader(text, path)
    return PolygonFile(path, names, polygons, box)


def _box(values, path: Path, where: str) -> tuple[float, float, float, float]:
    try:
        x0, y0, x1, y1 = (float(v) for v in values)
    except (TypeError, ValueError):
        raise InputFileError(f"{path}: {where}: expected the box as xmin ymin xmax ymax, got "
                             f"{values!r}") from None
    if not (x1 > x0 and y1 > y0):
        raise InputFileError(f"{path}: {where}: the box {values!r} has no area "
                             f"(expected xmin < xmax and ymin < ymax)")
    return x0, y0, x1, y1


def _read_wkt(text: str, path: Path):
    names, polygons, box = [], [], None
    for number, line in enumerate(text.splitlines(), start=1):
        line = line.strip()
        if line.lower().startswith(f"# {BOX_NAME}:"):
            box = _box(line.split(":", 1)[1].split(), path, f"line {number}")
            continue
        if not line or line.startswith("#"):
            continue
        try:
            geometry = shapely.from_wkt(line)
        except GEOSException as err:
            raise InputFileError(f"{path}: line {number}: not valid WKT ({err})") from None
        names.append(f"{len(names)} (line {number})")
        polygons.append(geometry)
    return names, polygons, box


def _read_geojson(text: str, path: Path):
    try:
        data = json.loads(text) if text.strip() else {"type": "FeatureCollection",
                                                        "features": []}
    except json.JSONDecodeError as err:
        raise InputFileError(f"{path}: not valid JSON ({err})") from None
    if not isinstance(data, dict):
        raise InputFileError(f"{path}: expected a GeoJSON object, found a "
                             f"{type(data).__name__}")
    box = _box(data["bbox"], path, "bbox") if "bbox" in data else None
    if data.get("type") == "FeatureCollection":
        items = [(_feature_name(k, f), f.get("geometry") if isinstance(f, dict) else None)
                 for k, f in enumerate(data.get("features") or [])]
    elif data.get("type") == "GeometryCollection":
        items = [(str(k), g) for k, g in enumerate(data.get("geometries") or [])]
    else:
        items = [("0", data)]
    names, polygons = [], []
    for name, geometry in items:
        try:
            polygons.append(shapely.from_geojson(json.dumps(geometry)))
        except (GEOSException, TypeError, ValueError) as err:
            raise InputFileError(f"{path}: grain {name}: not a GeoJSON geometry ({err})") from None
        names.append(name)
    return names, polygons, box


def _feature_name(index: int, feature) -> str:
    if not isinstance(feature, dict):
        return str(index)
    if feature.get("id") is not None:
        return str(feature["id"])
    name = (feature.get("properties") or {}).get("name")
    return str(name) if name is not None else str(index)


def _read_csv(text: str, path: Path):
    rows = list(csv.reader(text.splitlines()))
    rows = [row for row in rows if row and any(cell.strip() for cell in row)]
    if not rows:
        return [], [], None
    header = [cell.strip().lower() for cell in rows[0]]
    if not {"grain", "x", "y"} <= set(header):
        raise InputFileError(f"{path}: line 1: expected the columns grain,x,y, got "
                             f"{','.join(rows[0])}")
    col = {name: header.index(name) for name in ("grain", "x", "y")}
    vertices: dict[str, list] = {}
    for number, row in enumerate(rows[1:], start=2):
        try:
            grain = row[col["grain"]].strip()
            point = (float(row[col["x"]]), float(row[col["y"]]))
        except (IndexError, ValueError):
            raise InputFileError(f"{path}: line {number}: expected grain,x,y with numbers x "
                                 f"and y, got {','.join(row)}") from None
        vertices.setdefault(grain, []).append(point)
    corners = vertices.pop(BOX_NAME, None)
    box = None
    if corners is not None:
        corners = np.array(corners)
        box = _box([*corners.min(axis=0), *corners.max(axis=0)], path, f"grain {BOX_NAME}")
    for name, points in vertices.items():
        if len(points) < 3:
            raise InputFileError(f"{path}: grain {name}: {len(points)} vertices, a polygon "
                                 f"needs at least 3")
    return list(vertices), [shapely.Polygon(v) for v in vertices.values()], box
