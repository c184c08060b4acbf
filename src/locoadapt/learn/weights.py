"""Learned CPG-RBF weights and their versioned JSON file format.

File format (``format: "locoadapt-weights"``, ``version: 1``)::

    {"format": "locoadapt-weights", "version": 1,
     "robot": "morf", "n_kernels": 20, "joint_types": ["tc", "cf", "ft"],
     "sigma2": 0.04, "learning_frequency_hz": 0.3,
     "task": "walk", "seed": 0, "created_by": "locoadapt learn walk ...",
     "base": [[...3 floats...] x 20],                 # W_b0, rad
     "modules": {"steer": [[...] x 20], "climb": ...}} # W_b1, W_b2 (absent = zeros)

``robot`` and ``joint_types`` must match the :class:`~locoadapt.robots.spec.RobotSpec` the
weights are loaded for, and module names must be registered modules. Loading checks every
field and names the file and the field that is wrong.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from locoadapt.errors import UserError
from locoadapt.io import load_json, save_json_atomic
from locoadapt.robots import get_robot, resolve_robot, robot_names
from locoadapt.robots.spec import RobotSpec
from locoadapt.schema import Reader, is_integer
from locoadapt.tasks.modules import SubBehaviour, module_names

FORMAT = "locoadapt-weights"
VERSION = 1


@dataclass
class WeightSet:
    """Base pattern W_b0 (H, J) and module weights W_bn (H, J) by module name (rad), for
    ``robot`` (J = its joint types per leg; a spec, a registered name, or None for the
    registry's default robot)."""

    base: np.ndarray
    modules: dict[str, np.ndarray] = field(default_factory=dict)
    meta: dict[str, Any] = field(default_factory=dict)
    robot: RobotSpec | str | None = None

    def __post_init__(self) -> None:
        self.robot = resolve_robot(self.robot)

    @classmethod
    def zeros(cls, n_kernels: int = 20, robot: RobotSpec | str | None = None) -> WeightSet:
        """All-zero weights: the standing pose, no modules (the 'no prior' start)."""
        robot = resolve_robot(robot)
        return cls(np.zeros((n_kernels, robot.n_joint_types)), robot=robot)

    @property
    def n_kernels(self) -> int:
        """Number of RBF kernels H."""
        return self.base.shape[0]

    def module(self, name: str) -> np.ndarray:
        """W_bn of module ``name`` (zeros if not learned)."""
        return self.modules.get(name, np.zeros_like(self.base))

    def module_stack(self, modules: Sequence[SubBehaviour],
                     enabled: Sequence[SubBehaviour]) -> list[np.ndarray]:
        """Weights of ``modules`` in that order; those not in ``enabled`` get zeros."""
        names = {m.name for m in enabled}
        return [self.module(m.name) if m.name in names else np.zeros_like(self.base)
                for m in modules]

    def merged(self, other: WeightSet, *, base: bool = False,
               modules: Sequence[SubBehaviour] = ()) -> WeightSet:
        """A copy with the base (``base=True``) and/or the named modules taken from
        ``other``."""
        out = WeightSet(self.base.copy(), {k: v.copy() for k, v in self.modules.items()},
                        dict(self.meta), self.robot)
        if base:
            out.base = other.base.copy()
        for m in modules:
            out.modules[m.name] = other.module(m.name).copy()
        return out

    def to_json(self) -> dict[str, Any]:
        """The versioned JSON form (see the module docstring)."""
        return {
            **{k: v for k, v in self.meta.items() if k not in ("format", "version")},
            "format": FORMAT, "version": VERSION, "robot": self.robot.name,
            "n_kernels": int(self.n_kernels), "joint_types": list(self.robot.joint_types),
            "base": self.base.tolist(),
            "modules": {k: v.tolist() for k, v in self.modules.items()},
        }

    def save(self, path: Path) -> Path:
        """Write the weights file atomically; returns its path."""
        return save_json_atomic(Path(path), self.to_json())


def merge_learned(base: WeightSet,
                  learned: Sequence[tuple[SubBehaviour, WeightSet]]) -> WeightSet:
    """A copy of ``base`` (its base pattern and meta) with each module's weights taken from
    the weight set that learned it."""
    out = base.merged(base)
    for module, ws in learned:
        out = out.merged(ws, modules=(module,))
    return out


def load_weights(path: Path | str, robot: RobotSpec | str | None = None) -> WeightSet:
    """Read a weights file for ``robot`` (None: the registered robot the file names), or
    the ``weights.json`` of a run directory (``combined.json`` in a directory of shipped
    weights); :class:`UserError` naming the file and field if it is wrong."""
    path = Path(path)
    if path.is_dir():
        run_file, shipped = path / "weights.json", path / "combined.json"
        path = shipped if not run_file.exists() and shipped.exists() else run_file
    return read_weights(load_json(path, what="weights"), f"weights file {path}", robot)


MAX_WEIGHT_RAD = 10.0
"""|w| of every weight is at most 10 rad (learned weights are below 1 rad; the joints'
range is about +-2 rad): larger values are a broken file, not a gait."""
_REQUIRED = ("format", "version", "robot", "n_kernels", "base")
_OPTIONAL = ("joint_types", "modules", "sigma2", "learning_frequency_hz", "task", "seed",
             "best_run", "final_reward_per_run", "created_by", "notes")


def read_weights(d: dict[str, Any], source: str,
                 robot: RobotSpec | str | None = None) -> WeightSet:
    """Validate a parsed weights file strictly (one :class:`UserError` naming ``source``,
    the field and what was expected) and build the :class:`WeightSet`.

    Rules: ``format``/``version`` "locoadapt-weights"/1; ``robot`` and ``joint_types`` (if
    given) those of ``robot`` (None: ``robot`` names a registered robot, whose they are);
    ``n_kernels``, ``sigma2`` and ``learning_frequency_hz`` (if given) the controller's
    (20, 0.04, 0.3: the CPG-RBF network these weights drive);
    ``base`` and each of ``modules`` (registered module names) an n_kernels x J list of
    finite numbers with |w| <= 10 rad; the informational fields (task, created_by, notes:
    strings; seed, best_run: integers >= 0; final_reward_per_run: numbers) of their
    type; no other fields.
    """
    from locoadapt.control.controller import ControllerConfig

    r = Reader(source)
    r.obj(d, "", _REQUIRED, _OPTIONAL)
    r.constant(d["format"], "format", FORMAT)
    if not is_integer(d["version"]) or d["version"] != VERSION:
        r.fail("version", f"{VERSION} (this locoadapt reads version {VERSION} only)",
               d["version"])
    if robot is None:
        if not isinstance(d["robot"], str) or d["robot"] not in robot_names():
            r.fail("robot", f"a registered robot ({', '.join(robot_names())})", d["robot"])
        robot = get_robot(d["robot"])
    robot = resolve_robot(robot)
    if d["robot"] != robot.name and isinstance(d["robot"], str) and d["robot"] in robot_names():
        r.fail("robot", f'"{robot.name}" (these weights are the {d["robot"]}\'s: pass --robot '
               f'{d["robot"]})', d["robot"])
    r.constant(d["robot"], "robot", robot.name)
    if "joint_types" in d and d["joint_types"] != list(robot.joint_types):
        r.fail("joint_types", f"{list(robot.joint_types)}", d["joint_types"])
    controller = ControllerConfig()
    h = r.integer(d["n_kernels"], "n_kernels", ge=1)
    if h != controller.n_kernels:
        r.fail("n_kernels", f"{controller.n_kernels} (the CPG-RBF network's kernels)", h)
    for key, value in (("sigma2", controller.sigma2),
                       ("learning_frequency_hz", controller.learning_frequency_hz)):
        if key in d and not math.isclose(r.number(d[key], key), value, rel_tol=1e-9):
            r.fail(key, f"{value} (the controller's; weights for another one would "
                   "drive a different gait)", d[key])
    for key in ("task", "created_by", "notes"):
        if key in d:
            r.string(d[key], key, max_length=10_000, nonempty=False)
    for key in ("seed", "best_run"):
        if key in d:
            r.integer(d[key], key, ge=0)
    if "final_reward_per_run" in d:
        rewards = r.list(d["final_reward_per_run"], "final_reward_per_run", max_length=10_000,
                         what="rewards")
        for i, v in enumerate(rewards):
            r.number(v, f"final_reward_per_run[{i}]")
    shape = (h, robot.n_joint_types)

    def arr(value: Any, name: str) -> np.ndarray:
        rows = r.list(value, name, length=shape[0], what=f"rows of {shape[1]} weights (rad)")
        out = np.array([r.vector(row, f"{name}[{i}]", shape[1], ge=-MAX_WEIGHT_RAD,
                                 le=MAX_WEIGHT_RAD, what="weights (rad)")
                        for i, row in enumerate(rows)], dtype=float)
        return out.reshape(shape)

    base = arr(d["base"], "base")
    mods = d.get("modules", {})
    if not isinstance(mods, dict):
        r.fail("modules", "an object mapping module names to weights", mods)
    known = module_names()
    for k in mods:
        if k not in known:
            r.fail(f"modules.{k}", f"a module name among {list(known)}", k)
    modules = {k: arr(v, f"modules.{k}") for k, v in mods.items()}
    meta = {k: v for k, v in d.items() if k not in ("base", "modules")}
    return WeightSet(base, modules, meta, robot)


def shipped_weights_dir(robot: RobotSpec | str | None = None) -> Path:
    """Folder of the weights shipped for ``robot`` (None: the default robot), in its robot
    folder; :class:`UserError` if it ships none."""
    spec = resolve_robot(robot)
    if spec.weights_dir is None or not (spec.weights_dir / "combined.json").is_file():
        raise UserError(f"robot {spec.name!r} ships no weights: learn them (make weights "
                        f"ROBOT={spec.name}, or locoadapt learn walk --robot {spec.name}) and "
                        "pass --weights")
    return spec.weights_dir


def load_shipped(robot: RobotSpec | str | None = None,
                 modules: Sequence[SubBehaviour] = ()) -> WeightSet:
    """The shipped weights of ``robot`` (None: the default robot): base and modules merged
    (``combined.json`` of :func:`shipped_weights_dir`); where one of ``modules`` is not in
    it, the framework's modules are merged in from ``modules.json`` next to it (if shipped:
    ``make modules``), whose base must be the same."""
    spec = resolve_robot(robot)
    folder = shipped_weights_dir(spec)
    ws = load_weights(folder / "combined.json", spec)
    extra = folder / "modules.json"
    if any(m.name not in ws.modules for m in modules) and extra.is_file():
        more = load_weights(extra, spec)
        if not np.array_equal(more.base, ws.base):
            raise UserError(f"weights file {extra}: its base is not that of combined.json "
                            "(relearn the framework's modules: make modules)")
        ws = WeightSet(ws.base, {**ws.modules, **{k: v for k, v in more.modules.items()
                                                  if k not in ws.modules}}, ws.meta, ws.robot)
    return ws
