"""ROS ``map_server`` maps: a YAML file plus a PGM/PNG image, read by nav2's ``map_io`` rules and written as map_saver does.

Reading (nav2_map_server ``loadMapYaml`` + ``loadMapFromFile``):

* required YAML keys ``image`` (relative to the YAML's folder unless absolute), ``resolution``, ``origin``
  ``[x, y, yaw]``, ``occupied_thresh``, ``free_thresh``, ``negate``; ``mode`` is optional (``trinary``).
  Beyond nav2, thresholds must lie in [0, 1] with ``free_thresh <= occupied_thresh`` and ``resolution > 0``.
* the image is made gray (colour: Pillow's ``L`` luma; 16-bit: scaled to 8 bits), ``p = v / 255`` in float32,
  and unless ``negate`` ``p = 1 - p`` (dark = occupied).
* ``trinary``: ``p >= occupied_thresh`` -> 100, ``p <= free_thresh`` -> 0 (free wins when both), else -1 (unknown);
  ``scale``: as trinary, and values strictly between the thresholds become
  ``round(100 * (p - free) / (occupied - free))``; in both, a pixel with alpha < 255 is unknown.
* ``raw``: the gray value itself, values above 100 unknown (alpha ignored).
* image row 0 is the top of the map (nav2 flips it into the OccupancyGrid's bottom-first rows; this
  project's grids keep row 0 on top, so no flip is needed here and ``data`` keeps the image's order).

To a planning grid (:func:`ros_grid`): a cell is an obstacle when its value is >= ``lethal`` (100, the nav2
static layer's ``lethal_cost_threshold``) or unknown, unless ``unknown="free"``. The grid's ``cell_size`` is
the resolution and its ``origin`` the YAML's ``origin``.

Writing (:func:`write_ros_map`, map_saver's trinary output): occupied 0, free 254, unknown 205, a P5 PGM
and a YAML with ``mode: trinary``, ``negate: 0``, ``occupied_thresh: 0.65`` and ``free_thresh: 0.196`` (ROS 1
map_saver's value: with nav2's 0.25, 205 reads back as free, p = 0.196 <= 0.25, and unknown would not survive).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from agv_aco.core.grid import GridMap
from agv_aco.maps.errors import MapFormatError
from agv_aco.plain import replace_atomically, write_text_atomic
from agv_aco.validate import MAX_INPUT_BYTES, input_file

MODES = ("trinary", "scale", "raw")
UNKNOWN = -1
OCCUPIED = 100
FREE = 0
#: map_saver's pixel values (trinary)
SAVE_OCCUPIED, SAVE_FREE, SAVE_UNKNOWN = 0, 254, 205
YAML_SUFFIXES = (".yaml", ".yml")


@dataclass(frozen=True, eq=False)
class RosMap:
    """A map_server map as read: ``data`` (H, W) int8 OccupancyGrid values (-1 unknown, 0..100), image row 0 on top."""

    data: np.ndarray
    resolution: float
    origin: tuple[float, float, float]
    mode: str = "trinary"
    negate: bool = False
    occupied_thresh: float = 0.65
    free_thresh: float = 0.25
    image: str = ""
    name: str = ""


def is_ros_yaml(path: str | os.PathLike) -> bool:
    """True for a ``.yaml``/``.yml`` path (a map_server map description)."""
    return str(path).lower().endswith(YAML_SUFFIXES)


def _yaml_fields(path: Path) -> tuple[dict, dict[str, int]]:
    """The YAML mapping and the line of each top-level key (for errors that name the line)."""
    import yaml

    text = path.read_bytes()
    try:
        text = text.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise MapFormatError(path, text[: exc.start].count(b"\n") + 1, "expected UTF-8 YAML text") from None
    try:
        node = yaml.compose(text, Loader=yaml.SafeLoader)
        doc = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = mark.line + 1 if mark is not None else None
        raise MapFormatError(path, line, f"expected YAML: {getattr(exc, 'problem', None) or exc}") from None
    if not isinstance(doc, dict):
        raise MapFormatError(path, 1, "expected a YAML mapping with image, resolution, origin, thresholds and negate")
    lines = {}
    if isinstance(node, yaml.MappingNode):
        for key, _ in node.value:
            lines[str(key.value)] = key.start_mark.line + 1
    return doc, lines


def _field(path: Path, doc: dict, lines: dict[str, int], key: str, kind: str):
    """One required field, checked: ``kind`` is 'text', 'real', 'origin' or 'negate'."""
    line = lines.get(key)
    if key not in doc:
        raise MapFormatError(path, None, f"field '{key}' is missing (nav2's map_io requires it)")
    v = doc[key]
    if kind == "text":
        if not isinstance(v, str) or not v:
            raise MapFormatError(path, line, f"field '{key}': expected a non-empty file name, found {v!r}")
        return v
    if kind == "real":
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise MapFormatError(path, line, f"field '{key}': expected a number, found {v!r}")
        return float(v)
    if kind == "origin":
        ok = isinstance(v, list) and len(v) == 3 and all(
            isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in v)
        if not ok:
            raise MapFormatError(path, line, f"field '{key}': expected [x, y, yaw] (3 numbers), found {v!r}")
        return float(v[0]), float(v[1]), float(v[2])
    # negate: nav2 reads an int, else a bool
    if isinstance(v, bool):
        return v
    if isinstance(v, int):
        return v != 0
    raise MapFormatError(path, line, f"field '{key}': expected 0, 1, true or false, found {v!r}")


def _gray_alpha(image_path: Path, yaml_path: Path, line: int | None) -> tuple[np.ndarray, np.ndarray | None]:
    """The image as uint8 gray (H, W) and its alpha (or None), as ImageMagick's grayscale + 'A' export give them."""
    from PIL import Image, UnidentifiedImageError

    try:
        p = input_file(image_path, "map image", MAX_INPUT_BYTES)
    except (FileNotFoundError, ValueError) as exc:
        raise MapFormatError(yaml_path, line, f"field 'image': {exc}") from None
    try:
        with Image.open(p) as im:
            im.load()
            mode = im.mode
            if mode == "P":
                im = im.convert("RGBA" if "transparency" in im.info else "RGB")
                mode = im.mode
            alpha = np.asarray(im.getchannel("A"), dtype=np.uint8) if mode in ("LA", "RGBA", "La", "RGBa", "PA") else None
            if mode in ("I;16", "I;16B", "I;16L", "I"):
                v = np.asarray(im, dtype=np.int64)
                gray = ((np.clip(v, 0, 65535) + 128) // 257).astype(np.uint8)
            elif mode in ("L", "LA", "1", "RGB", "RGBA", "CMYK", "YCbCr", "La", "RGBa", "PA"):
                gray = np.asarray(im.convert("L"), dtype=np.uint8)
            else:
                raise MapFormatError(yaml_path, line, f"field 'image': {p} has the unsupported pixel mode {mode!r}")
    except MapFormatError:
        raise
    except (UnidentifiedImageError, OSError, SyntaxError, ValueError) as exc:
        raise MapFormatError(yaml_path, line, f"field 'image': {p} is not a readable PGM/PNG image ({exc})") from None
    return gray, alpha


def occupancy_values(gray: np.ndarray, alpha: np.ndarray | None, mode: str, negate: bool, occupied_thresh: float,
                     free_thresh: float) -> np.ndarray:
    """nav2 map_io's pixel rule: uint8 gray (+ alpha) -> int8 OccupancyGrid values (-1, 0..100), same row order."""
    if mode == "raw":
        v = gray.astype(np.int16)
        return np.where(v > OCCUPIED, UNKNOWN, v).astype(np.int8)
    p = gray.astype(np.float32) / np.float32(255.0)
    if not negate:
        p = np.float32(1.0) - p
    occ_t, free_t = np.float32(occupied_thresh), np.float32(free_thresh)
    out = np.full(gray.shape, UNKNOWN, dtype=np.int8)
    out[p >= occ_t] = OCCUPIED
    out[p <= free_t] = FREE
    if mode == "scale":
        between = (p > free_t) & (p < occ_t)
        if between.any():
            scaled = (p[between] - free_t) / (occ_t - free_t) * np.float32(100.0)
            out[between] = np.floor(scaled + np.float32(0.5)).astype(np.int8)  # Eigen's round: half away from 0
    if alpha is not None:
        out[alpha < 255] = UNKNOWN
    return out


def read_ros_map(path: str | os.PathLike) -> RosMap:
    """Read a map_server YAML and its image; a bad field raises MapFormatError naming the file, line and field."""
    yaml_path = input_file(path, "map YAML", 1 << 20)
    doc, lines = _yaml_fields(yaml_path)
    image = _field(yaml_path, doc, lines, "image", "text")
    resolution = _field(yaml_path, doc, lines, "resolution", "real")
    if resolution <= 0:
        raise MapFormatError(yaml_path, lines.get("resolution"), f"field 'resolution': expected metres per pixel > 0, "
                                                                 f"found {resolution:g}")
    origin = _field(yaml_path, doc, lines, "origin", "origin")
    thresholds = {}
    for key in ("occupied_thresh", "free_thresh"):
        t = _field(yaml_path, doc, lines, key, "real")
        if not 0.0 <= t <= 1.0:
            raise MapFormatError(yaml_path, lines.get(key), f"field '{key}': expected a number in [0, 1], found {t:g}")
        thresholds[key] = t
    if thresholds["free_thresh"] > thresholds["occupied_thresh"]:
        raise MapFormatError(yaml_path, lines.get("free_thresh"),
                             f"field 'free_thresh': {thresholds['free_thresh']:g} is above occupied_thresh "
                             f"{thresholds['occupied_thresh']:g}")
    negate = _field(yaml_path, doc, lines, "negate", "negate")
    mode = doc.get("mode", "trinary")
    if mode not in MODES:
        raise MapFormatError(yaml_path, lines.get("mode"), f"field 'mode': expected one of {', '.join(MODES)}, found {mode!r}")
    image_path = Path(image) if os.path.isabs(image) else yaml_path.parent / image
    gray, alpha = _gray_alpha(image_path, yaml_path, lines.get("image"))
    data = occupancy_values(gray, alpha, mode, negate, thresholds["occupied_thresh"], thresholds["free_thresh"])
    data.setflags(write=False)
    return RosMap(data, resolution, origin, mode, negate, thresholds["occupied_thresh"], thresholds["free_thresh"],
                  str(image_path), yaml_path.stem)


def ros_grid(ros: RosMap, unknown: str = "obstacle", lethal: int = OCCUPIED) -> GridMap:
    """The planning grid of a map_server map: obstacles where the value is >= ``lethal`` or unknown (unless
    ``unknown="free"``)."""
    if unknown not in ("obstacle", "free"):
        raise ValueError(f"unknown must be 'obstacle' or 'free', got {unknown!r}")
    if isinstance(lethal, bool) or not isinstance(lethal, int) or not 1 <= lethal <= 100:
        raise ValueError(f"lethal must be an integer in 1..100, got {lethal!r}")
    occ = ros.data >= lethal
    if unknown == "obstacle":
        occ = occ | (ros.data == UNKNOWN)
    return GridMap(occ, ros.resolution, ros.name, ros.origin)


def load_ros_map(path: str | os.PathLike, unknown: str = "obstacle") -> GridMap:
    """Read a map_server YAML + image straight to a planning grid (see :func:`ros_grid`)."""
    return ros_grid(read_ros_map(path), unknown)


def write_ros_map(grid: GridMap | RosMap, path: str | os.PathLike, image: str | None = None) -> Path:
    """Write ``grid`` as map_saver does (trinary PGM: 0 occupied, 254 free, 205 unknown, + YAML); returns the image path.

    A GridMap's obstacles are written occupied and its free cells free; a RosMap's values by map_saver's
    thresholds (>= 65 occupied, 0..25 free, others and -1 unknown). Both files are written atomically.
    """
    from PIL import Image

    yaml_path = Path(path)
    if not is_ros_yaml(yaml_path):
        raise ValueError(f"ROS map file {yaml_path} must end in .yaml or .yml")
    image_name = image or yaml_path.with_suffix(".pgm").name
    if isinstance(grid, RosMap):
        d = grid.data.astype(np.int16)
        pix = np.full(d.shape, SAVE_UNKNOWN, dtype=np.uint8)
        pix[(d >= 0) & (d <= 25)] = SAVE_FREE
        pix[d >= 65] = SAVE_OCCUPIED
        resolution, origin = grid.resolution, grid.origin
    else:
        pix = np.where(grid.occupancy, SAVE_OCCUPIED, SAVE_FREE).astype(np.uint8)
        resolution, origin = grid.cell_size, grid.origin
    image_path = yaml_path.parent / image_name
    fmt = "PNG" if image_path.suffix.lower() == ".png" else "PPM"

    def write_image(tmp: Path) -> None:
        Image.fromarray(pix, mode="L").save(tmp, format=fmt)

    replace_atomically(image_path, write_image)
    text = (f"image: {image_name}\nmode: trinary\nresolution: {resolution!r}\n"
            f"origin: [{origin[0]!r}, {origin[1]!r}, {origin[2]!r}]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n")
    write_text_atomic(yaml_path, text)
    return image_path
