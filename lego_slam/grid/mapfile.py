"""Map files as the ROS map_server / Nav2 write and read them (PGM + YAML), and ``/map`` in a bag.

What ``map_saver`` writes (checked against ``nav2_map_server/src/map_io.cpp``
and ROS 1 ``map_server/src/map_saver.cpp``), in trinary mode:

- the image is flipped vertically: PGM row 0 is the *top* of the map (largest y),
  while ``OccupancyGrid.data`` row 0 is the bottom (the origin);
- cell values map to grey levels: unknown (−1, or anything outside 0..100) → 205,
  ``0 <= v <= round(100 * free_thresh)`` → 254, ``v >= round(100 * occupied_thresh)`` → 0,
  anything in between → 205;
- ``flavor="nav2"`` (ROS 2 ``map_saver_cli``, via GraphicsMagick): header
  ``P5\\n<w> <h>\\n255\\n``; YAML emitted by yaml-cpp with 3 significant digits,
  no trailing newline::

      image: map.pgm
      mode: trinary
      resolution: 0.05
      origin: [-10, -10, 0]
      negate: 0
      occupied_thresh: 0.65
      free_thresh: 0.196

- ``flavor="ros1"`` (ROS 1 ``map_saver``): header
  ``P5\\n# CREATOR: map_saver.cpp <res %.3f> m/pix\\n<w> <h>\\n255\\n``; YAML
  written with ``printf`` (``%f``), no ``mode`` key, a blank line at the end.

Two deliberate choices, both documented in ``save_map``: the default
``free_thresh`` is 0.196 (ROS 1's value) rather than Nav2's 0.25, because with
0.25 the loader reads grey 205 (unknown) back as *free*
(1 − 205/255 = 0.196 < 0.25); and where yaml-cpp's 3 significant digits would
move the origin (e.g. −12.345 → −12.3), the nav2 flavour writes the shortest
exact number instead, so that a saved map always loads back where it was.

Loading follows ``loadMapFromFile``: ``occ = 1 − grey/255`` (``grey/255`` with
``negate``), then trinary / scale / raw thresholds.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from ..core.atomic import atomic_path
from ..core.errors import MapError
from ..io.writer import BagWriter
from .grid import GridSpec

GREY_OCCUPIED, GREY_FREE, GREY_UNKNOWN = 0, 254, 205


@dataclass(frozen=True)
class MapMetadata:
    """The fields of a map YAML file (``image`` resolved to an absolute path)."""

    image: Path
    resolution: float
    origin: tuple[float, float, float]
    negate: int = 0
    occupied_thresh: float = 0.65
    free_thresh: float = 0.196
    mode: str = "trinary"


def occupancy_to_pgm(
    occupancy: np.ndarray, occupied_thresh: float = 0.65, free_thresh: float = 0.196
) -> np.ndarray:
    """(H, W) int8 −1/0..100 (row 0 = origin) → (H, W) uint8 grey image (row 0 = top), trinary."""
    occ = np.asarray(occupancy)
    if occ.ndim != 2:
        raise MapError(f"occupancy must be a 2-D array, got shape {occ.shape}")
    v = occ.astype(np.int16)
    free_int = int(np.rint(free_thresh * 100.0))
    occ_int = int(np.rint(occupied_thresh * 100.0))
    grey = np.full(v.shape, GREY_UNKNOWN, dtype=np.uint8)
    known = (v >= 0) & (v <= 100)
    grey[known & (v <= free_int)] = GREY_FREE
    grey[known & (v > free_int) & (v >= occ_int)] = GREY_OCCUPIED
    return grey[::-1].copy()


def pgm_to_occupancy(grey: np.ndarray, meta: MapMetadata) -> np.ndarray:
    """(H, W) grey image (row 0 = top) → (H, W) int8 occupancy (row 0 = origin), as Nav2 loads it."""
    shade = np.asarray(grey, dtype=np.float64) / 255.0
    occ = shade if meta.negate else 1.0 - shade
    out = np.full(shade.shape, -1, dtype=np.int8)
    if meta.mode == "trinary":
        out[occ < meta.free_thresh] = 0
        out[meta.occupied_thresh < occ] = 100
    elif meta.mode == "scale":
        mid = (occ >= meta.free_thresh) & (occ <= meta.occupied_thresh)
        out[occ < meta.free_thresh] = 0
        out[meta.occupied_thresh < occ] = 100
        scaled = np.rint((occ - meta.free_thresh) / (meta.occupied_thresh - meta.free_thresh) * 100.0)
        out[mid] = scaled[mid].astype(np.int8)
    elif meta.mode == "raw":
        pct = np.round(shade * 255.0)
        ok = (pct >= 0) & (pct <= 100)
        out[ok] = pct[ok].astype(np.int8)
    else:
        raise MapError(f"{meta.image}: unknown map mode {meta.mode!r} (trinary, scale or raw)")
    return out[::-1].copy()


def _g3(v: float) -> str:
    """yaml-cpp with ``Precision(3)``: C++ ostream default format, 3 significant digits."""
    if math.isnan(v):
        return ".nan"
    if math.isinf(v):
        return ".inf" if v > 0 else "-.inf"
    return format(v, ".3g")


def _g3_exact(v: float) -> str:
    """Like :func:`_g3`, but the shortest exact repr where 3 digits would change the value."""
    s = _g3(v)
    return s if float(s) == v else repr(float(v))


def _yaml_text(image: str, spec: GridSpec, occupied_thresh: float, free_thresh: float, flavor: str) -> str:
    x, y, yaw = spec.origin
    if flavor == "nav2":
        return (
            f"image: {image}\nmode: trinary\nresolution: {_g3_exact(spec.resolution)}\n"
            f"origin: [{_g3_exact(x)}, {_g3_exact(y)}, {_g3_exact(yaw)}]\nnegate: 0\n"
            f"occupied_thresh: {_g3(occupied_thresh)}\nfree_thresh: {_g3(free_thresh)}"
        )
    return (
        f"image: {image}\nresolution: {spec.resolution:f}\norigin: [{x:f}, {y:f}, {yaw:f}]\n"
        f"negate: 0\noccupied_thresh: {occupied_thresh:g}\nfree_thresh: {free_thresh:g}\n\n"
    )


def _pgm_header(spec: GridSpec, flavor: str) -> bytes:
    if flavor == "nav2":
        return f"P5\n{spec.width} {spec.height}\n255\n".encode("ascii")
    return (
        f"P5\n# CREATOR: map_saver.cpp {spec.resolution:.3f} m/pix\n{spec.width} {spec.height}\n255\n".encode(
            "ascii"
        )
    )


def save_map(
    yaml_path: str | os.PathLike[str],
    occupancy: np.ndarray,
    spec: GridSpec,
    *,
    occupied_thresh: float = 0.65,
    free_thresh: float = 0.196,
    flavor: str = "nav2",
) -> tuple[Path, Path]:
    """Write ``<name>.yaml`` + ``<name>.pgm`` byte-for-byte as ``map_saver`` does (trinary mode).

    Parameters
    ----------
    yaml_path : path
        Where the YAML goes; the image is written beside it with the same stem and ``.pgm``.
    occupancy : (H, W) int8
        −1 / 0..100, row 0 at the grid origin (``LogOddsGrid.to_occupancy()``).
    spec : GridSpec
        Resolution, origin and size (must match ``occupancy``).
    occupied_thresh, free_thresh : float
        Written to the YAML and used to classify cells; 0.196 rather than
        Nav2's default 0.25 (see the module docstring).
    flavor : {"nav2", "ros1"}
        Which ``map_saver`` to imitate.

    Returns
    -------
    (yaml_path, pgm_path)
        Both written atomically (image first, so the YAML never points to a missing image).
    """
    if flavor not in ("nav2", "ros1"):
        raise MapError(f"unknown map file flavor {flavor!r} (use 'nav2' or 'ros1')")
    occupancy = np.asarray(occupancy)
    if occupancy.shape != spec.shape:
        raise MapError(f"occupancy shape {occupancy.shape} does not match the grid {spec.shape}")
    if not 0.0 <= free_thresh < occupied_thresh <= 1.0:
        raise MapError(f"need 0 <= free_thresh < occupied_thresh <= 1, got {free_thresh}, {occupied_thresh}")
    yaml_path = Path(yaml_path)
    pgm_path = yaml_path.with_suffix(".pgm")
    grey = occupancy_to_pgm(occupancy, occupied_thresh, free_thresh)
    with atomic_path(pgm_path) as tmp:
        tmp.write_bytes(_pgm_header(spec, flavor) + grey.tobytes())
    with atomic_path(yaml_path) as tmp:
        tmp.write_bytes(_yaml_text(pgm_path.name, spec, occupied_thresh, free_thresh, flavor).encode())
    return yaml_path, pgm_path


def read_pgm(path: str | os.PathLike[str]) -> np.ndarray:
    """Read a binary (P5) or plain (P2) 8-bit PGM; comments allowed.  (H, W) uint8, row 0 = top."""
    path = Path(path)
    data = path.read_bytes()
    pos = 0
    tokens: list[bytes] = []
    while len(tokens) < 4:
        m = re.compile(rb"\s*(#[^\n]*\n\s*)*").match(data, pos)
        pos = m.end()
        m = re.compile(rb"\S+").match(data, pos)
        if m is None:
            raise MapError(f"{path}: truncated PGM header")
        tokens.append(m.group())
        pos = m.end()
    magic, w, h, maxval = tokens
    try:
        w, h, maxval = int(w), int(h), int(maxval)
    except ValueError:
        raise MapError(f"{path}: malformed PGM header {tokens!r}") from None
    if magic not in (b"P5", b"P2"):
        raise MapError(f"{path}: not a greyscale PGM (magic {magic.decode(errors='replace')!r})")
    if not 0 < maxval < 256:
        raise MapError(f"{path}: only 8-bit PGM maps are supported (maxval {maxval})")
    if magic == b"P5":
        body = data[pos + 1 : pos + 1 + w * h]  # exactly one whitespace byte after maxval
        if len(body) != w * h:
            raise MapError(f"{path}: PGM holds {len(body)} pixel bytes, header says {w} x {h}")
        img = np.frombuffer(body, dtype=np.uint8).reshape(h, w)
    else:
        vals = np.array(data[pos:].split(), dtype=np.int64)
        if vals.size != w * h:
            raise MapError(f"{path}: PGM holds {vals.size} values, header says {w} x {h}")
        img = vals.reshape(h, w).astype(np.uint8)
    if maxval != 255:
        img = np.rint(img.astype(float) * 255.0 / maxval).astype(np.uint8)
    return img.copy()


def read_map_yaml(yaml_path: str | os.PathLike[str]) -> MapMetadata:
    """Parse a map YAML (the keys Nav2's ``loadMapYaml`` requires), resolving ``image``."""
    yaml_path = Path(yaml_path)
    try:
        doc = yaml.safe_load(yaml_path.read_text())
    except yaml.YAMLError as exc:
        raise MapError(f"{yaml_path}: not valid YAML ({exc})") from None
    if not isinstance(doc, dict):
        raise MapError(f"{yaml_path}: a map YAML must be a mapping")
    for key in ("image", "resolution", "origin", "occupied_thresh", "free_thresh"):
        if key not in doc:
            raise MapError(f"{yaml_path}: missing key {key!r}")
    origin = doc["origin"]
    if not isinstance(origin, list) or len(origin) != 3:
        raise MapError(f"{yaml_path}: 'origin' must hold 3 numbers [x, y, yaw], got {origin!r}")
    image = Path(str(doc["image"]))
    if not image.is_absolute():
        image = yaml_path.parent / image
    try:
        return MapMetadata(
            image=image,
            resolution=float(doc["resolution"]),
            origin=tuple(float(v) for v in origin),
            negate=int(doc.get("negate", 0)),
            occupied_thresh=float(doc["occupied_thresh"]),
            free_thresh=float(doc["free_thresh"]),
            mode=str(doc.get("mode", "trinary")),
        )
    except (TypeError, ValueError) as exc:
        raise MapError(f"{yaml_path}: bad value ({exc})") from None


def load_map(
    yaml_path: str | os.PathLike[str], frame_id: str = "map"
) -> tuple[np.ndarray, GridSpec, MapMetadata]:
    """Load a map_server map: ``(occupancy (H, W) int8 row 0 = origin, spec, metadata)``."""
    meta = read_map_yaml(yaml_path)
    if not meta.image.exists():
        raise MapError(f"{yaml_path}: image {meta.image} does not exist")
    if meta.image.suffix.lower() in (".pgm", ".pnm"):
        grey = read_pgm(meta.image)
    else:
        from PIL import Image  # pillow: optional, only for non-PGM images

        with Image.open(meta.image) as im:
            grey = np.asarray(im.convert("L"))
    h, w = grey.shape
    spec = GridSpec(w, h, meta.resolution, meta.origin, frame_id)
    return pgm_to_occupancy(grey, meta), spec, meta


def write_map_bag(
    bag_path: str | os.PathLike[str],
    occupancy: np.ndarray,
    spec: GridSpec,
    *,
    stamp: float = 0.0,
    topic: str = "/map",
    storage: str = "mcap",
) -> Path:
    """Write ``occupancy`` as one ``nav_msgs/OccupancyGrid`` on ``topic`` into a new ROS 2 bag.

    The topic is recorded latched (transient-local QoS, like ``map_server``'s ``/map``), so a
    viewer that joins after the single message still gets the map.
    """
    occupancy = np.asarray(occupancy, dtype=np.int8)
    if occupancy.shape != spec.shape:
        raise MapError(f"occupancy shape {occupancy.shape} does not match the grid {spec.shape}")
    with BagWriter(bag_path, storage=storage, latched_topics=[topic]) as w:
        w.occupancy_grid(
            topic,
            stamp,
            occupancy,
            resolution=spec.resolution,
            origin_xyyaw=spec.origin,
            frame_id=spec.frame_id,
        )
    return Path(bag_path)
