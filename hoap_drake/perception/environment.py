"""The files that hold what the front end perceives, and its Drake geometry.

Thesis 6.2.4: the boxes are "written with the plane to an environment file" the planner reads.
The data types (`Environment`, `Plane`, `Obstacle`) are in `hoap_drake.environment`.

- Files: `write_environment_xml` (version 1), `write_environment_json`, `load_environment`
  (raises `DataError` naming the file, the line and the field).
- Drake geometry of the perceived obstacles: `environment_sdf`, `AddPerceivedObstacles`,
  `obstacle_pose`.

XML layout and derivations: docs/chapter6.md#environment-file
"""

import json
import xml.parsers.expat
from pathlib import Path
from typing import Sequence

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

from hoap_drake.environment import Environment, Obstacle, Plane
from hoap_drake.errors import DataError
from hoap_drake.io import write_json_atomic, write_text_atomic

FORMAT_VERSION = 1


# ----------------------------------------------------------------------------- files


def _fmt(values) -> str:
    return " ".join(f"{float(v):.6g}" for v in np.ravel(values))


def _rpy(R) -> np.ndarray:
    return RollPitchYaw(RotationMatrix(np.asarray(R))).vector()


def environment_xml(env: Environment) -> str:
    """The environment as the XML text of docs/chapter6.md#environment-file."""
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             f'<environment version="{FORMAT_VERSION}" frame="{env.frame}" units="m">']
    a, b, c, d = env.floor.coefficients
    lines.append(f'  <floor a="{a:.9g}" b="{b:.9g}" c="{c:.9g}" d="{d:.9g}" '
                 f'inliers="{env.floor.inliers}"/>')
    if env.bounds is not None:
        x0, x1, y0, y1 = env.bounds
        lines.append(f'  <bounds xmin="{x0:.6g}" xmax="{x1:.6g}" ymin="{y0:.6g}" ymax="{y1:.6g}"/>')
    for o in env.obstacles:
        lines.append(f'  <obstacle id="{o.id}" points="{o.n_points}">')
        lines.append(f'    <pose xyz="{_fmt(o.center)}" rpy="{_fmt(_rpy(o.rotation))}"/>')
        lines.append(f'    <size xyz="{_fmt(o.size)}"/>')
        lines.append(f'    <aabb min="{_fmt(o.aabb_min)}" max="{_fmt(o.aabb_max)}"/>')
        lines.append('  </obstacle>')
    lines.append('</environment>')
    return "\n".join(lines) + "\n"


def environment_dict(env: Environment) -> dict:
    """The environment as plain JSON-ready data."""
    return {
        "version": FORMAT_VERSION,
        "frame": env.frame,
        "units": "m",
        "floor": {"normal": env.floor.normal.tolist(), "offset": env.floor.offset,
                  "coefficients": env.floor.coefficients.tolist(), "inliers": env.floor.inliers},
        "bounds": None if env.bounds is None else dict(zip(("xmin", "xmax", "ymin", "ymax"),
                                                           env.bounds)),
        "obstacles": [{"id": o.id, "points": o.n_points, "center": o.center.tolist(),
                       "size": o.size.tolist(), "rpy": _rpy(o.rotation).tolist(),
                       "rotation": o.rotation.tolist(), "aabb_min": o.aabb_min.tolist(),
                       "aabb_max": o.aabb_max.tolist()} for o in env.obstacles],
    }


def write_environment_xml(path, env: Environment) -> Path:
    return write_text_atomic(Path(path), environment_xml(env))


def write_environment_json(path, env: Environment) -> Path:
    return write_json_atomic(Path(path), environment_dict(env))


def load_environment(path) -> Environment:
    """Reads an environment file (``.xml`` or ``.json``); DataError naming file, line and field."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as e:
        raise DataError(f"environment file {path} cannot be read: {e.strerror}") from e
    except UnicodeDecodeError as e:
        raise DataError(f"environment file {path}: not UTF-8 text (byte {e.start} is "
                        f"0x{e.object[e.start]:02x}); give a .xml or .json file written by "
                        "hoap-drake") from None
    if path.suffix.lower() == ".json":
        return _from_json(path, text)
    if path.suffix.lower() == ".xml":
        return _from_xml(path, text)
    raise DataError(f"environment file {path}: unknown format {path.suffix!r}; give a .xml or "
                    ".json file written by hoap-drake")


class _Element:
    def __init__(self, tag, attrs, line):
        self.tag, self.attrs, self.line, self.children = tag, attrs, line, []


def _parse_xml(path: Path, text: str) -> _Element:
    parser = xml.parsers.expat.ParserCreate()
    stack: list[_Element] = []
    root: list[_Element] = []

    def start(tag, attrs):
        element = _Element(tag, attrs, parser.CurrentLineNumber)
        (stack[-1].children if stack else root).append(element)
        stack.append(element)

    def end(tag):
        stack.pop()

    parser.StartElementHandler = start
    parser.EndElementHandler = end
    try:
        parser.Parse(text, True)
    except xml.parsers.expat.ExpatError as e:
        raise DataError(f"{path}, line {e.lineno}: not well-formed XML "
                        f"({xml.parsers.expat.ErrorString(e.code)})") from e
    return root[0]


def _floats(path, element: _Element, attr: str, n: int) -> np.ndarray:
    where = f"{path}, line {element.line}: <{element.tag}>"
    if attr not in element.attrs:
        raise DataError(f"{where} has no {attr!r} attribute; write {n} number(s) there")
    try:
        values = np.array([float(v) for v in element.attrs[attr].split()])
    except ValueError:
        raise DataError(f"{where} {attr}={element.attrs[attr]!r} is not {n} number(s)") from None
    if values.size != n or not np.all(np.isfinite(values)):
        raise DataError(f"{where} {attr}={element.attrs[attr]!r} must be {n} finite number(s)")
    return values


def _child(path, element: _Element, tag: str) -> _Element:
    found = [c for c in element.children if c.tag == tag]
    if len(found) != 1:
        raise DataError(f"{path}, line {element.line}: <{element.tag}> must hold exactly one "
                        f"<{tag}>, found {len(found)}")
    return found[0]


def _from_xml(path: Path, text: str) -> Environment:
    root = _parse_xml(path, text)
    if root.tag != "environment":
        raise DataError(f"{path}, line {root.line}: the root element is <{root.tag}>, not "
                        "<environment>")
    version = root.attrs.get("version")
    if version != str(FORMAT_VERSION):
        raise DataError(f"{path}, line {root.line}: <environment version={version!r}> is not the "
                        f"supported version {FORMAT_VERSION}")
    floor_el = _child(path, root, "floor")
    coeffs = np.array([_floats(path, floor_el, k, 1)[0] for k in "abcd"])
    try:
        floor = Plane(coeffs[:3], coeffs[3], int(floor_el.attrs.get("inliers", 0)))
    except (DataError, ValueError) as e:
        raise DataError(f"{path}, line {floor_el.line}: <floor>: {e}") from e
    bounds = None
    bounds_el = [c for c in root.children if c.tag == "bounds"]
    if bounds_el:
        b = bounds_el[0]
        bounds = tuple(_floats(path, b, k, 1)[0] for k in ("xmin", "xmax", "ymin", "ymax"))
    obstacles = []
    for el in root.children:
        if el.tag != "obstacle":
            continue
        oid = el.attrs.get("id")
        if not oid:
            raise DataError(f"{path}, line {el.line}: <obstacle> has no id attribute")
        pose = _child(path, el, "pose")
        aabb = _child(path, el, "aabb")
        try:
            obstacles.append(Obstacle(
                id=oid, center=_floats(path, pose, "xyz", 3),
                size=_floats(path, _child(path, el, "size"), "xyz", 3),
                rotation=RotationMatrix(RollPitchYaw(_floats(path, pose, "rpy", 3))).matrix(),
                aabb_min=_floats(path, aabb, "min", 3), aabb_max=_floats(path, aabb, "max", 3),
                n_points=int(el.attrs.get("points", 0))))
        except ValueError as e:
            raise DataError(f"{path}, line {el.line}: <obstacle id={oid!r}>: {e}") from e
        except DataError as e:
            raise DataError(f"{path}, line {el.line}: {e}") from e
    try:
        return Environment(floor, tuple(obstacles), bounds, root.attrs.get("frame", "world"))
    except DataError as e:
        raise DataError(f"{path}: {e}") from e


def _from_json(path: Path, text: str) -> Environment:
    try:
        data = json.loads(text)
    except json.JSONDecodeError as e:
        raise DataError(f"{path}, line {e.lineno}: not valid JSON ({e.msg})") from e

    def get(d, key, where):
        if not isinstance(d, dict) or key not in d:
            raise DataError(f"{path}: {where} has no {key!r} field")
        return d[key]

    def vec(value, n, where):
        try:
            v = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise DataError(f"{path}: {where} = {value!r} is not {n} numbers") from None
        if v.shape != (n,) or not np.all(np.isfinite(v)):
            raise DataError(f"{path}: {where} = {value!r} must be {n} finite numbers")
        return v

    def count(d, key, where):
        value = d.get(key, 0)
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            raise DataError(f"{path}: {where}.{key} = {value!r} must be a count (an integer "
                            ">= 0)")
        return value

    def text_field(d, key, where, default=None):
        value = d.get(key, default) if default is not None else get(d, key, where)
        if not isinstance(value, str) or not value:
            raise DataError(f"{path}: {where + '.' if where else ''}{key} = {value!r} must be a "
                            "non-empty text")
        return value

    if get(data, "version", "the file") != FORMAT_VERSION:
        raise DataError(f"{path}: version {data['version']!r} is not the supported version "
                        f"{FORMAT_VERSION}")
    floor_d = get(data, "floor", "the file")
    normal = vec(get(floor_d, "normal", "floor"), 3, "floor.normal")
    offset = float(vec([get(floor_d, "offset", "floor")], 1, "floor.offset")[0])
    inliers = count(floor_d, "inliers", "floor")
    try:
        floor = Plane(normal, offset, inliers)
    except DataError as e:
        raise DataError(f"{path}: floor: {e}") from e
    b = data.get("bounds")
    bounds = None
    if b is not None:
        bounds = tuple(float(vec([get(b, k, "bounds")], 1, f"bounds.{k}")[0])
                       for k in ("xmin", "xmax", "ymin", "ymax"))
    obstacles = []
    items = get(data, "obstacles", "the file")
    if not isinstance(items, list):
        raise DataError(f"{path}: obstacles must be a list")
    for k, o in enumerate(items):
        where = f"obstacles[{k}]"
        fields = dict(
            id=text_field(o, "id", where),
            center=vec(get(o, "center", where), 3, f"{where}.center"),
            size=vec(get(o, "size", where), 3, f"{where}.size"),
            rotation=RotationMatrix(RollPitchYaw(vec(get(o, "rpy", where), 3,
                                                     f"{where}.rpy"))).matrix(),
            aabb_min=vec(get(o, "aabb_min", where), 3, f"{where}.aabb_min"),
            aabb_max=vec(get(o, "aabb_max", where), 3, f"{where}.aabb_max"),
            n_points=count(o, "points", where))
        try:
            obstacles.append(Obstacle(**fields))
        except DataError as e:
            raise DataError(f"{path}: {where}: {e}") from e
    try:
        return Environment(floor, tuple(obstacles), bounds,
                           text_field(data, "frame", "", default="world"))
    except DataError as e:
        raise DataError(f"{path}: {e}") from e


# ----------------------------------------------------------------------------- Drake geometry


def obstacle_pose(obstacle: Obstacle) -> RigidTransform:
    """The box's pose X_WB in World."""
    return RigidTransform(RotationMatrix(obstacle.rotation), obstacle.center)


def environment_sdf(env: Environment, model_name: str = "perceived_obstacles",
                    rgba: Sequence[float] = (0.35, 0.35, 0.38, 0.8)) -> str:
    """SDFormat text of one model whose single link ``obstacles`` holds a box (visual and
    collision) per perceived obstacle, posed in the link's frame; weld the link to the world."""
    colour = _fmt(rgba)
    geoms = []
    for o in env.obstacles:
        pose = f"{_fmt(o.center)} {_fmt(_rpy(o.rotation))}"
        size = _fmt(np.maximum(o.size, 1e-4))
        for role in ("visual", "collision"):
            material = f"<material><diffuse>{colour}</diffuse></material>" if role == "visual" else ""
            geoms.append(f'      <{role} name="{o.id}_{role}"><pose>{pose}</pose>'
                         f'<geometry><box><size>{size}</size></box></geometry>{material}</{role}>')
    body = "\n".join(geoms)
    return f'''<?xml version="1.0"?>
<!-- Obstacles perceived by hoap_drake's front end (boxes standing on the floor), in World. -->
<sdf version="1.7">
  <model name="{model_name}">
    <link name="obstacles">
      <inertial><mass>1.0</mass></inertial>
{body}
    </link>
  </model>
</sdf>
'''


def write_environment_sdf(path, env: Environment) -> Path:
    return write_text_atomic(Path(path), environment_sdf(env))


def AddPerceivedObstacles(plant, env: Environment, parser=None,
                          model_name: str = "perceived_obstacles"):
    """Adds the perceived boxes to a MultibodyPlant (not finalized), welded to the world;
    returns the model instance."""
    from pydrake.multibody.parsing import Parser

    parser = parser or Parser(plant)
    (model,) = parser.AddModelsFromString(environment_sdf(env, model_name), "sdf")
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("obstacles", model))
    return model
