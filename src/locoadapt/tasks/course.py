"""The course of the paper's Figure 3A, as one data structure (:class:`CourseLayout`).

A predetermined path (a polyline, arcs included); named sections along it (arc length),
each in a phase of the course (the settled straight, the steering phase, the steps) for
per-phase metrics; zones where the motor performance drops; walls and steps as boxes.
Variants are JSON files in the same format (``CourseLayout.to_json`` / ``from_json``).

Default layout (metres; the robot starts at the origin facing +x), in the paper's order
(Fig. 3A snapshots 1-9):

- 0-45 m: the straight, long enough for the DIL to settle from 0.30 Hz (its rise takes
  about 180 s on MORF); its last 15 m are the "settled straight";
- the steering phase: a 90 degree left turn, 2 m past a wall on the right, the 1.5 m
  slow-motor zone (30% slower servos) from the wall's end into a 90 degree right turn,
  then an S-bend (45 degrees left, 45 degrees right), all on 1.5 m radius arcs;
- three steps of 0.04 m (0.04, 0.08, 0.12 m), 0.6 m treads, 1.6 m wide, then 3.5 m on the
  top step to the finish.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from functools import cached_property
from pathlib import Path

import numpy as np

from locoadapt.errors import UserError
from locoadapt.io import load_json
from locoadapt.robots.spec import RobotSpec
from locoadapt.schema import Reader
from locoadapt.sim.randomize import DEFAULT_VARIATION
from locoadapt.sim.scene import HOLD_EQUALITY, Box
from locoadapt.sim.sensors import Observation, SensorNoise
from locoadapt.tasks.base import Episode, Task
from locoadapt.tasks.modules import PAPER, SubBehaviour, get_module, module_names, suite_modules
from locoadapt.tasks.walk import WALK_WEIGHTS


@dataclass(frozen=True)
class Section:
    """Named along-path interval ``[start_m, end_m)`` (arc length, m) in a ``phase`` of the
    course (sections of one phase are scored together): a label for plots and per-phase
    statistics; it changes nothing in the simulation."""

    name: str
    start_m: float
    end_m: float
    phase: str = ""

    def __post_init__(self) -> None:
        if not self.phase:
            object.__setattr__(self, "phase", self.name)


SETTLED_STRAIGHT = "settled straight"
STEERING = "steering"
STEPS = "steps"
"""The phases of the default course the paper's claims are judged on."""


@dataclass(frozen=True)
class Zone:
    """Along-path interval ``[start_m, end_m)`` (arc length, m) in which the servos run at
    ``motor_performance`` (1.0 nominal, 0.7 = 30% slower)."""

    name: str
    start_m: float
    end_m: float
    motor_performance: float = 1.0


@dataclass(frozen=True)
class CourseLayout:
    """A course as data: waypoints (m), named sections and slow-motor zones along the path (arc
    length, m), walls and steps as boxes, the step risers' arc lengths, the waypoint
    radius and the trial time limit (s)."""
    waypoints: tuple[tuple[float, float], ...]
    sections: tuple[Section, ...]
    slow_zones: tuple[Zone, ...]
    walls: tuple[Box, ...] = ()
    steps: tuple[Box, ...] = ()
    step_positions_m: tuple[float, ...] = ()
    """Arc length of each step's riser along the path (for stuck detection)."""
    lookahead_m: float = 0.5
    """The path follower steers toward the point this far ahead on the path (m)."""
    max_time_s: float = 1200.0
    modules: tuple[str, ...] | None = None
    """The modules that get signals on this course, by name (None: the paper's suite,
    steer and climb, :data:`~locoadapt.tasks.modules.PAPER`)."""

    def __post_init__(self) -> None:
        # a contract of the code that builds layouts; files are checked by from_json
        if len(self.waypoints) < 2:
            raise ValueError("CourseLayout.waypoints: expected at least 2 points")
        if not 0 < self.max_time_s < math.inf:
            raise ValueError("CourseLayout.max_time_s: expected a finite positive number")
        for z in self.slow_zones:
            if not 0 < z.motor_performance <= 1 or z.end_m <= z.start_m:
                raise ValueError(f"CourseLayout slow zone {z.name!r}: expected 0 < "
                                 f"motor_performance <= 1 and end_m > start_m")

    # --- geometry ----------------------------------------------------------------------
    @cached_property
    def points(self) -> np.ndarray:
        return np.asarray(self.waypoints, dtype=float)

    @cached_property
    def segment_lengths(self) -> np.ndarray:
        return np.linalg.norm(np.diff(self.points, axis=0), axis=1)

    @cached_property
    def _segment_starts(self) -> np.ndarray:
        return np.concatenate([[0.0], np.cumsum(self.segment_lengths)])[:-1]

    @property
    def length_m(self) -> float:
        """Path length (m)."""
        return float(self.segment_lengths.sum())

    def progress(self, xy: np.ndarray) -> np.ndarray:
        """(n,) arc length (m) of the closest point on the path to each (n, 2) position."""
        p = self.points
        a, b = p[:-1], p[1:]
        ab = b - a
        t = np.einsum("nsk,sk->ns", xy[:, None, :] - a[None], ab) / np.einsum("sk,sk->s", ab, ab)
        t = np.clip(t, 0.0, 1.0)
        closest = a[None] + t[..., None] * ab[None]
        dist = np.linalg.norm(xy[:, None, :] - closest, axis=2)
        seg = np.argmin(dist, axis=1)
        return self._segment_starts[seg] + t[np.arange(len(seg)), seg] * self.segment_lengths[seg]

    def point_at(self, s: np.ndarray) -> np.ndarray:
        """(n, 2) points of the path at arc lengths ``s`` (clipped to the path)."""
        s = np.clip(np.asarray(s, dtype=float), 0.0, self.length_m)
        seg = np.clip(np.searchsorted(self._segment_starts, s, side="right") - 1, 0,
                      len(self.segment_lengths) - 1)
        t = (s - self._segment_starts[seg]) / self.segment_lengths[seg]
        a, b = self.points[seg], self.points[seg + 1]
        return a + t[..., None] * (b - a)

    @property
    def phases(self) -> tuple[str, ...]:
        """The phases of the sections, in order of first appearance."""
        return tuple(dict.fromkeys(z.phase for z in self.sections))

    def motor_performance(self, s: np.ndarray) -> np.ndarray:
        """(n,) motor performance at arc lengths ``s``."""
        perf = np.ones_like(s, dtype=float)
        for z in self.slow_zones:
            perf[(s >= z.start_m) & (s < z.end_m)] = z.motor_performance
        return perf

    def section_index(self, s: np.ndarray) -> np.ndarray:
        """(n,) index into :attr:`sections` at arc lengths ``s`` (the last one past its end)."""
        idx = np.zeros(np.shape(s), dtype=int)
        for i, z in enumerate(self.sections):
            idx[np.asarray(s) >= z.start_m] = i
        return idx

    def boxes(self) -> tuple[Box, ...]:
        return tuple(self.walls) + tuple(self.steps)

    # --- files -------------------------------------------------------------------------
    def course_modules(self) -> tuple[SubBehaviour, ...]:
        """The registered modules this course feeds (:attr:`modules`); a
        :class:`UserError` for a name no module has."""
        if self.modules is None:
            return suite_modules(PAPER)
        try:
            return tuple(get_module(name) for name in self.modules)
        except ValueError as err:
            raise UserError(f"course layout modules: {err}") from None

    def to_json(self) -> dict:
        d = asdict(self)
        if d["modules"] is None:        # the paper's suite: the files written before
            del d["modules"]
        for key in ("walls", "steps"):
            for box in d[key]:
                if box["pitch_rad"] == 0:
                    del box["pitch_rad"]
        d["format"] = "locoadapt-course"
        d["version"] = 1
        return d

    @classmethod
    def from_json(cls, d: dict, source: str = "course layout") -> CourseLayout:
        """The layout of a parsed JSON object, validated strictly (:func:`read_layout`):
        one :class:`UserError` naming ``source``, the field and what was expected."""
        return read_layout(d, source)

    @classmethod
    def load(cls, path: Path) -> CourseLayout:
        """Read a layout JSON file (one clear error naming the file and field otherwise)."""
        return cls.from_json(load_json(Path(path), what="course layout"), f"course layout {path}")

    def with_slow_performance(self, performance: float) -> CourseLayout:
        """A copy whose slow zones have motor performance ``performance``."""
        return replace(self, slow_zones=tuple(replace(z, motor_performance=performance)
                                              for z in self.slow_zones))

    def with_step_width(self, width_m: float) -> CourseLayout:
        """A copy whose steps are ``width_m`` wide (across the path), centred as before."""
        return replace(self, steps=tuple(
            replace(b, half_size=(b.half_size[0], width_m / 2, b.half_size[2]))
            for b in self.steps))

    def with_step_height(self, height_m: float) -> CourseLayout:
        """A copy whose steps rise by ``height_m`` each (step i is (i + 1) x as high)."""
        return replace(self, steps=tuple(
            replace(b, pos=(b.pos[0], b.pos[1], height_m * (i + 1) / 2),
                    half_size=(b.half_size[0], b.half_size[1], height_m * (i + 1) / 2))
            for i, b in enumerate(self.steps)))


MAX_EXTENT_M = 1e4
"""Positions and box sizes in a layout file are within +-10 km (MuJoCo and the path
follower are not meant for more)."""
MAX_ARC_M = 1e9
"""Arc lengths of sections, zones and risers are at most 1e9 m (the default course's last
section ends there: "to the end")."""
MAX_TIME_S = 1e6
"""A trial's time limit is at most 1e6 s (11.6 days of simulated walking)."""
MAX_ITEMS = 10_000
"""At most this many waypoints, sections, zones, boxes or risers in a layout file."""
MIN_SEGMENT_M = 1e-6
"""Consecutive waypoints must be at least this far apart (a zero-length segment has no
direction)."""
_LAYOUT_KEYS = ("format", "version", "waypoints", "sections")
_LAYOUT_OPTIONAL = ("slow_zones", "walls", "steps", "step_positions_m", "lookahead_m",
                    "max_time_s", "modules")


def reserved_names(robot: RobotSpec | None = None) -> frozenset[str]:
    """Geom names a layout's boxes must not take: the scene's own ("floor", "hold") and
    the robot's geoms and bodies (None: those of every registered robot, since a layout
    file may be walked by any of them)."""
    import xml.etree.ElementTree as ET

    from locoadapt.robots import get_robot, robot_names

    robots = [robot] if robot is not None else [get_robot(n) for n in robot_names()]
    names = {el.get("name") for r in robots for el in ET.parse(r.mjcf_path).getroot().iter()
             if el.tag in ("geom", "body")}
    return frozenset({"floor", HOLD_EQUALITY} | {n for n in names if n})


def read_layout(d: dict, source: str = "course layout") -> CourseLayout:
    """Validate a parsed course layout file strictly and build the layout.

    Rules (each violation is one :class:`UserError` naming ``source`` and the field):
    ``format``/``version`` are "locoadapt-course"/1; no unknown fields anywhere;
    ``waypoints``: 2 or more [x, y] points (2-D), finite, within +-10 km, consecutive
    points distinct; ``sections``: a non-empty list of {name, start_m, end_m[, phase]},
    unique names, 0 <= start_m < end_m, ordered and not overlapping; ``slow_zones``: the
    same with a required ``motor_performance`` in (0, 1]; ``walls``/``steps``: boxes
    {name, pos [x, y, z], half_size [3 numbers > 0][, yaw_rad][, rgba [4 in 0..1]]},
    names unique and not reserved (:func:`reserved_names`); ``step_positions_m``:
    non-decreasing arc lengths >= 0; ``lookahead_m`` > 0; ``max_time_s`` in (0, 1e6];
    ``modules``: names of registered modules, each once (absent: the paper's suite).
    """
    r = Reader(source)
    r.obj(d, "", _LAYOUT_KEYS, _LAYOUT_OPTIONAL)
    r.constant(d["format"], "format", "locoadapt-course")
    r.constant(d["version"], "version", 1)
    points = r.list(d["waypoints"], "waypoints", min_length=2, max_length=MAX_ITEMS,
                    what="[x, y] points (m)")
    waypoints = tuple(r.vector(p, f"waypoints[{i}]", 2, ge=-MAX_EXTENT_M, le=MAX_EXTENT_M,
                               what="coordinates x, y (m)")
                      for i, p in enumerate(points))
    for i in range(1, len(waypoints)):
        if math.dist(waypoints[i - 1], waypoints[i]) < MIN_SEGMENT_M:
            r.fail(f"waypoints[{i}]", f"a point other than waypoints[{i - 1}] (a path "
                   "segment needs a length)", points[i])
    sections = tuple(Section(**kw) for kw in _intervals(r, d["sections"], "sections",
                                                        min_length=1, phase=True))
    zones = tuple(Zone(**kw) for kw in _intervals(r, d.get("slow_zones", []), "slow_zones",
                                                  min_length=0, performance=True))
    reserved = reserved_names()
    boxes: dict[str, tuple[Box, ...]] = {}
    names: list[tuple[str, str]] = []
    for key in ("walls", "steps"):
        items = r.list(d.get(key, []), key, max_length=MAX_ITEMS, what="boxes")
        boxes[key] = tuple(_box(r, b, f"{key}[{i}]", reserved) for i, b in enumerate(items))
        names += [(f"{key}[{i}].name", b.name) for i, b in enumerate(boxes[key])]
    r.unique(names, "box name")
    risers = r.list(d.get("step_positions_m", []), "step_positions_m", max_length=MAX_ITEMS,
                    what="arc lengths (m)")
    positions = tuple(r.number(v, f"step_positions_m[{i}]", ge=0, le=MAX_ARC_M)
                      for i, v in enumerate(risers))
    for i in range(1, len(positions)):
        if positions[i] < positions[i - 1]:
            r.fail(f"step_positions_m[{i}]", f"a number >= {positions[i - 1]:g} (the risers "
                   "in order along the path)", risers[i])
    lookahead = r.number(d.get("lookahead_m", 0.5), "lookahead_m", gt=0, le=MAX_EXTENT_M,
                         what="m")
    max_time = r.number(d.get("max_time_s", 1200.0), "max_time_s", gt=0, le=MAX_TIME_S,
                        what="s")
    modules = None
    if "modules" in d:
        from locoadapt.tasks.modules import module_names

        items = r.list(d["modules"], "modules", max_length=MAX_ITEMS, what="module names")
        known = module_names()
        modules = []
        for i, item in enumerate(items):
            name = r.string(item, f"modules[{i}]")
            if name not in known:
                r.fail(f"modules[{i}]", f"a registered module name ({', '.join(known)})",
                       item)
            modules.append(name)
        r.unique([(f"modules[{i}]", m) for i, m in enumerate(modules)], "module name")
        modules = tuple(modules)
    return CourseLayout(waypoints=waypoints, sections=sections, slow_zones=zones,
                        walls=boxes["walls"], steps=boxes["steps"], step_positions_m=positions,
                        lookahead_m=lookahead, max_time_s=max_time, modules=modules)


def _intervals(r: Reader, value, key: str, min_length: int, phase: bool = False,
               performance: bool = False) -> list[dict]:
    """Sections or zones: named, ordered, non-overlapping [start_m, end_m) intervals."""
    items = r.list(value, key, min_length=min_length, max_length=MAX_ITEMS,
                   what="{name, start_m, end_m, ...} objects")
    required = ("name", "start_m", "end_m") + (("motor_performance",) if performance else ())
    out: list[dict] = []
    for i, item in enumerate(items):
        path = f"{key}[{i}]"
        r.obj(item, path, required, ("phase",) if phase else ())
        kw = {"name": r.string(item["name"], f"{path}.name")}
        kw["start_m"] = r.number(item["start_m"], f"{path}.start_m", ge=0, le=MAX_ARC_M,
                                 what="arc length in m")
        kw["end_m"] = r.number(item["end_m"], f"{path}.end_m", gt=kw["start_m"], le=MAX_ARC_M,
                               what="m, after its start_m")
        if phase and "phase" in item:
            kw["phase"] = r.string(item["phase"], f"{path}.phase")
        if performance:
            kw["motor_performance"] = r.number(item["motor_performance"],
                                               f"{path}.motor_performance", gt=0, le=1,
                                               what="1 nominal, 0.7 = 30% slower")
        if out and kw["start_m"] < out[-1]["end_m"]:
            r.fail(f"{path}.start_m", f"a number >= {out[-1]['end_m']:g} (the end_m of "
                   f"{key}[{i - 1}]: {key} in order, not overlapping)", item["start_m"])
        out.append(kw)
    r.unique([(f"{key}[{i}].name", kw["name"]) for i, kw in enumerate(out)], "name")
    return out


def _box(r: Reader, d, path: str, reserved: frozenset[str]) -> Box:
    r.obj(d, path, ("name", "pos", "half_size"), ("yaw_rad", "rgba", "pitch_rad"))
    name = r.string(d["name"], f"{path}.name", max_length=100)
    if name in reserved:
        r.fail(f"{path}.name", "a name that the scene or the robot does not use (reserved: "
               "floor, hold and the robot's geoms)", name)
    return Box(
        name=name,
        pos=r.vector(d["pos"], f"{path}.pos", 3, ge=-MAX_EXTENT_M, le=MAX_EXTENT_M,
                     what="coordinates x, y, z (m)"),
        half_size=r.vector(d["half_size"], f"{path}.half_size", 3, gt=0, le=MAX_EXTENT_M,
                           what="half extents (m)"),
        yaw_rad=r.number(d.get("yaw_rad", 0.0), f"{path}.yaw_rad", ge=-100, le=100,
                         what="rad"),
        rgba=r.vector(d.get("rgba", [0.6, 0.6, 0.6, 1.0]), f"{path}.rgba", 4, ge=0, le=1,
                      what="colour components r, g, b, a"),
        pitch_rad=r.number(d.get("pitch_rad", 0.0), f"{path}.pitch_rad", gt=-math.pi / 2,
                           lt=math.pi / 2, what="rad, a ramp's slope"))


STEP_TREAD_M = 0.6
FINISH_ON_TOP_M = 3.5
"""Walking distance on the top step from its riser to the end of the path (m)."""
STEP_WIDTH_M = 1.6
"""Width of the steps across the path (m); see README ("Course") for the stuck rates at
1.6 m and 3 m."""
TURN_RADIUS_M = 1.5
WALL_OFFSET_M = 0.55
"""The wall stands this far to the right of the path (m)."""
WALL_LENGTH_M = 1.5
SLOW_ZONE_M = 1.5


class _Path:
    """Builds a polyline from straights and arcs (left turns positive), noting arc lengths."""

    def __init__(self) -> None:
        self.points = [(0.0, 0.0)]
        self.heading = 0.0
        self.length = 0.0

    def straight(self, length_m: float) -> float:
        x, y = self.points[-1]
        self.points.append((x + length_m * math.cos(self.heading),
                            y + length_m * math.sin(self.heading)))
        self.length += length_m
        return self.length

    def arc(self, angle_rad: float, radius_m: float = TURN_RADIUS_M,
            step_rad: float = math.radians(7.5)) -> float:
        n = max(1, round(abs(angle_rad) / step_rad))
        for _ in range(n):
            # a chord of the arc: straight along the mean heading of the piece
            d = angle_rad / n
            chord = 2 * radius_m * math.sin(abs(d) / 2)
            self.heading += d / 2
            self.straight(chord)
            self.heading += d / 2
        return self.length


def _box_along(name: str, origin: tuple[float, float], heading: float, start_m: float,
               length_m: float, lateral_m: float, half_width_m: float, height_m: float,
               rgba) -> Box:
    """A box on the ground ``length_m`` long along ``heading`` from ``start_m`` past
    ``origin``, its centre ``lateral_m`` to the left of the line (negative: right)."""
    c, s = math.cos(heading), math.sin(heading)
    along = start_m + length_m / 2
    x = origin[0] + along * c - lateral_m * s
    y = origin[1] + along * s + lateral_m * c
    return Box(name, (x, y, height_m / 2), (length_m / 2, half_width_m, height_m / 2),
               yaw_rad=heading, rgba=rgba)


def default_course(step_height_m: float = 0.04, slow_performance: float = 0.7,
                   straight_m: float = 45.0, settled_m: float = 15.0,
                   step_width_m: float = STEP_WIDTH_M, max_time_s: float = 1500.0
                   ) -> CourseLayout:
    """The default course (see the module docstring): a ``straight_m`` straight whose last
    ``settled_m`` are the settled straight, the steering phase, three steps of
    ``step_height_m`` and ``step_width_m``."""
    path = _Path()
    s_straight = path.straight(straight_m)
    s_turn1 = path.arc(math.pi / 2)
    wall_origin, wall_heading = path.points[-1], path.heading
    s_wall = s_turn1 + WALL_LENGTH_M
    path.straight(2.0)
    path.arc(-math.pi / 2)
    path.arc(math.pi / 4)
    s_steering = path.arc(-math.pi / 4)
    approach_m = 1.5
    s_riser = s_steering + approach_m
    top_m = 2 * STEP_TREAD_M + FINISH_ON_TOP_M
    steps_origin, steps_heading = path.points[-1], path.heading
    path.straight(approach_m + top_m)
    risers = tuple(s_riser + i * STEP_TREAD_M for i in range(3))
    steps = tuple(
        _box_along(f"step{i}", steps_origin, steps_heading, approach_m + i * STEP_TREAD_M,
                   top_m - i * STEP_TREAD_M + 0.5, 0.0, step_width_m / 2,
                   step_height_m * (i + 1), (0.55 - 0.05 * i, 0.5, 0.45, 1.0))
        for i in range(3))
    wall = _box_along("wall", wall_origin, wall_heading, 0.0, WALL_LENGTH_M, -WALL_OFFSET_M,
                      0.05, 0.3, (0.7, 0.7, 0.75, 1.0))
    s_slow_end = s_wall + SLOW_ZONE_M
    return CourseLayout(
        waypoints=tuple(path.points),
        sections=(Section("straight", 0.0, s_straight - settled_m),
                  Section(SETTLED_STRAIGHT, s_straight - settled_m, s_straight),
                  Section("left turn", s_straight, s_turn1, STEERING),
                  Section("wall", s_turn1, s_wall, STEERING),
                  Section("slow motors", s_wall, s_slow_end, STEERING),
                  Section("right turn and S-bend", s_slow_end, s_steering, STEERING),
                  Section("approach", s_steering, s_riser - 0.3),
                  Section(STEPS, s_riser - 0.3, risers[-1] + STEP_TREAD_M),
                  Section("finish", risers[-1] + STEP_TREAD_M, 1e9)),
        slow_zones=(Zone("slow motors", s_wall, s_slow_end, slow_performance),),
        walls=(wall,),
        steps=steps,
        step_positions_m=risers,
        max_time_s=max_time_s,
    )


SHORT_STRAIGHT_M = 6.0
"""The short course's straight (m), the paper's proportions: the straight is a small part of
the course (the default's 45 m straight is there for the DIL's slow rise, about 100 s); its
last :data:`SHORT_SETTLED_M` are the settled straight."""
SHORT_SETTLED_M = 3.0


def short_course() -> CourseLayout:
    """The default course with a 6 m straight (:data:`SHORT_STRAIGHT_M`)."""
    return default_course(straight_m=SHORT_STRAIGHT_M, settled_m=SHORT_SETTLED_M)


def _along(box: Box, origin: tuple[float, float], heading: float, offset_m: float) -> Box:
    """``box`` (laid out along +x from 0) moved ``offset_m`` along a path that leaves
    ``origin`` in direction ``heading``."""
    c, s = math.cos(heading), math.sin(heading)
    x, y = box.pos[0] + offset_m, box.pos[1]
    return replace(box, pos=(origin[0] + x * c - y * s, origin[1] + x * s + y * c, box.pos[2]),
                   yaw_rad=heading)


ADVANCED_GAP_M = 0.6
"""Walking between two obstacles of the advanced course (m)."""


def advanced_course(straight_m: float = SHORT_STRAIGHT_M, settled_m: float = SHORT_SETTLED_M,
                    max_time_s: float = 1500.0) -> CourseLayout:
    """A course that needs all five modules (issue 19): a ``straight_m`` straight, a
    90 degree left turn (steer), then on one straight the obstacle task's two low bars
    (obstacle), its up and down ramps (tilt), the low task's three beams overhead (low)
    and the paper's three 0.04 m steps (climb), each as in its module's task, 0.6 m apart;
    every registered module on."""
    from locoadapt.tasks.low import BAR_X_M as BEAM_X_M
    from locoadapt.tasks.low import low_bars
    from locoadapt.tasks.obstacle import BAR_X_M, bar_boxes
    from locoadapt.tasks.tilt import PLATEAU_M, RAMP_LENGTH_M, ramp_boxes

    path = _Path()
    s_straight = path.straight(straight_m)
    s_turn = path.arc(math.pi / 2)
    origin, heading = path.points[-1], path.heading
    gap = ADVANCED_GAP_M
    # each group laid out along +x from 0 as in its task, shifted along the path
    bars_at = gap - BAR_X_M[0]
    bars_end = gap + BAR_X_M[-1] - BAR_X_M[0]
    ramps_at = bars_end + gap
    ramps_end = ramps_at + 2 * RAMP_LENGTH_M + PLATEAU_M
    beams_at = ramps_end + gap - BEAM_X_M[0]
    beams_end = ramps_end + gap + BEAM_X_M[-1] - BEAM_X_M[0]
    riser = beams_end + gap
    top_m = 2 * STEP_TREAD_M + FINISH_ON_TOP_M
    path.straight(riser + top_m)
    walls = (tuple(_along(b, origin, heading, bars_at) for b in bar_boxes(prefix="adv_bar"))
             + tuple(_along(b, origin, heading, ramps_at - 0.30)
                     for b in ramp_boxes(0.30, prefix="adv_ramp"))
             + tuple(_along(b, origin, heading, beams_at) for b in low_bars(prefix="adv_beam")))
    steps = tuple(
        _box_along(f"step{i}", origin, heading, riser + i * STEP_TREAD_M,
                   top_m - i * STEP_TREAD_M + 0.5, 0.0, STEP_WIDTH_M / 2, 0.04 * (i + 1),
                   (0.55 - 0.05 * i, 0.5, 0.45, 1.0))
        for i in range(3))
    risers = tuple(s_turn + riser + i * STEP_TREAD_M for i in range(3))
    return CourseLayout(
        waypoints=tuple(path.points),
        sections=(Section("straight", 0.0, s_straight - settled_m),
                  Section(SETTLED_STRAIGHT, s_straight - settled_m, s_straight),
                  Section("left turn", s_straight, s_turn, STEERING),
                  Section("obstacle bars", s_turn, s_turn + bars_end + gap / 2),
                  Section("ramps", s_turn + bars_end + gap / 2, s_turn + ramps_end + gap / 2),
                  Section("beams", s_turn + ramps_end + gap / 2, s_turn + beams_end + gap / 2),
                  Section(STEPS, s_turn + beams_end + gap / 2, risers[-1] + STEP_TREAD_M),
                  Section("finish", risers[-1] + STEP_TREAD_M, 1e9)),
        slow_zones=(), walls=walls, steps=steps, step_positions_m=risers,
        max_time_s=max_time_s, modules=module_names())


NAMED_COURSES: dict[str, Callable[[], CourseLayout]] = {"paper": default_course,
                                                        "short": short_course,
                                                        "advanced": advanced_course}
"""Courses by name (``study course --course NAME``)."""


@dataclass
class PathFollower:
    """Desired heading toward the point ``lookahead_m`` ahead on the path of the closest
    point (pure pursuit): it follows the path's turns and steers back onto it when the
    robot has drifted sideways (a cross-track correction from the path the course gives)."""

    layout: CourseLayout

    def __call__(self, xy: np.ndarray, progress_m: np.ndarray) -> np.ndarray:
        target = self.layout.point_at(progress_m + self.layout.lookahead_m)
        d = target - xy
        return np.arctan2(d[:, 1], d[:, 0])


# --- the course as a registry task ------------------------------------------------------

YAW_NOISE_RAD = 0.01
"""Std of the IMU heading noise per tick (rad), on what the controller sees."""
JOINT_NOISE_RAD = 0.0015
"""Std of the joint position read-out noise (rad; about one XM430 encoder count x 1)."""
INIT_NOISE_RAD = 0.02
"""Std of the seeded initial joint perturbation of each trial (rad)."""
FINISH_MARGIN_M = 0.3
"""A trial is finished once its progress along the path is within this of the end (m)."""


@dataclass
class CourseEpisode(Episode):
    follower: PathFollower | None = None
    _progress: tuple = ()

    def progress_of(self, layout: CourseLayout, obs: Observation) -> np.ndarray:
        """Progress (m) along the path of ``obs`` (computed once per observation)."""
        if not self._progress or self._progress[0] is not obs:
            self._progress = (obs, layout.progress(obs.body_pos[:, :2]))
        return self._progress[1]


@dataclass(frozen=True)
class CourseTask(Task):
    """The course (paper section 3.2, Fig. 3A) as a task: its scene, every module's pathway,
    the desired heading toward the current waypoint, the motor performance of the slow
    zones set by progress before each tick, sensor noise on what the controller sees, and
    the finish line. Rollouts are scored with the walking reward terms (the paper defines
    no course reward; the course experiment reports its own metrics)."""

    layout: CourseLayout = field(default_factory=lambda: default_course())

    def start(self, n_sims: int, rng: np.random.Generator, common: bool = False) -> Episode:
        return CourseEpisode(np.zeros(n_sims), 0.0, PathFollower(self.layout))

    def progress(self, episode: Episode, obs: Observation) -> np.ndarray:
        return episode.progress_of(self.layout, obs)

    def before_tick(self, episode: Episode, sim, obs: Observation) -> None:
        sim.set_motor_performance(self.layout.motor_performance(self.progress(episode, obs)))

    def desired_heading(self, episode: Episode, time_s: float, obs: Observation) -> np.ndarray:
        return episode.follower(obs.body_pos[:, :2], self.progress(episode, obs))

    def record_extras(self, episode: Episode, sim, obs: Observation) -> dict[str, np.ndarray]:
        s = self.progress(episode, obs)
        return {"progress_m": s, "section": self.layout.section_index(s),
                "motor_performance": sim.motor_performance.copy()}

    def finished(self, episode: Episode, obs: Observation) -> np.ndarray:
        return self.progress(episode, obs) >= self.layout.length_m - FINISH_MARGIN_M


def make_course_task(robot: RobotSpec, layout: CourseLayout | None = None) -> CourseTask:
    """The course as a registry task (scene of ``layout``, the layout's modules on: the
    paper's steer and climb unless it names others, the sensor noise and trial-to-trial
    variation of the course experiment)."""
    layout = layout or default_course()
    return CourseTask(name="course", robot=robot, duration_s=layout.max_time_s,
                      reward_weights=WALK_WEIGHTS, boxes=layout.boxes(),
                      uses_modules=layout.course_modules(), learnable=False,
                      noise=SensorNoise(YAW_NOISE_RAD, JOINT_NOISE_RAD),
                      init_noise_rad=INIT_NOISE_RAD, variation=DEFAULT_VARIATION,
                      layout=layout)
