"""Copy learned weights into the package (the robot's shipped weights folder: MORF's is
``src/locoadapt/weights``, another robot's is ``weights/`` in its robot folder).

``make weights [ROBOT=NAME]`` learns walk, steer and climb with the paper's protocol (5 runs
x 100 iterations x 8 rollouts, seed 0) and then runs ``python -m locoadapt.experiments.ship
runs/weights [ROBOT]``, which copies each task's ``weights.json``, ``config.json`` and
``progress.csv`` into that folder and merges ``combined.json`` (base from walk, modules
from steer and climb) -- the file ``demo``, ``course`` and the tests use.
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

from locoadapt.errors import UserError
from locoadapt.learn.weights import load_weights, merge_learned
from locoadapt.robots import DEFAULT_ROBOT, resolve_robot
from locoadapt.robots.spec import RobotSpec
from locoadapt.tasks import FRAMEWORK, learning_order


def _copy_runs(run_root: Path, order, robot: RobotSpec, dest: Path | None) -> Path:
    """Copy ``run_root/TASK``'s weights, config and progress log of every task of ``order``
    into ``dest`` (None: ``robot``'s shipped weights folder) as ``TASK.json``,
    ``TASK_config.json`` and ``TASK_progress.csv``; returns the folder."""
    if dest is None and robot.weights_dir is None:
        raise UserError(f"robot {robot.name!r} has no folder for shipped weights "
                        "(RobotSpec.weights_dir)")
    dest = dest or robot.weights_dir
    dest.mkdir(parents=True, exist_ok=True)
    for task in order:
        src = run_root / task.name
        for name, target in (("weights.json", f"{task.name}.json"),
                             ("config.json", f"{task.name}_config.json"),
                             ("progress.csv", f"{task.name}_progress.csv")):
            shutil.copyfile(src / name, dest / target)
    return dest


def ship(run_root: Path, dest: Path | None = None,
         robot: RobotSpec | str | None = None) -> Path:
    """Copy the learned weights, configs and progress logs of ``run_root/TASK`` for every
    task of :func:`~locoadapt.tasks.learning_order` (walk, steer, climb) into ``robot``'s
    shipped weights folder (None: the default robot's) and merge ``combined.json`` (the
    base from the first, each module from its task); returns its path."""
    robot = resolve_robot(robot)
    order = learning_order(robot)
    dest = _copy_runs(run_root, order, robot, dest)
    learned = [load_weights(dest / f"{t.name}.json", robot) for t in order]
    combined = merge_learned(learned[0], [(t.learns, ws) for t, ws in
                                          zip(order[1:], learned[1:], strict=True)])
    flag = "" if robot.name == DEFAULT_ROBOT else f" ROBOT={robot.name}"
    combined.meta = {**combined.meta, "task": "combined",
                     "created_by": f"make weights{flag} (locoadapt learn walk/steer/climb, "
                                   "seed 0)"}
    return combined.save(dest / "combined.json")


MODULES_FILE = "modules.json"
"""The shipped weights of the authors' framework's modules (obstacle, tilt, low), next to
``combined.json``, whose paper modules they leave untouched."""


def ship_modules(run_root: Path, dest: Path | None = None,
                 robot: RobotSpec | str | None = None) -> Path:
    """Copy the learned weights, configs and progress logs of ``run_root/TASK`` for every
    task of the framework's suite (``learning_order(suite=FRAMEWORK)``: obstacle, tilt,
    low; learned on the shipped base by ``make modules``) into ``robot``'s shipped weights
    folder and merge :data:`MODULES_FILE` (the shipped base and those modules alone);
    returns its path."""
    from locoadapt.learn.weights import load_shipped

    robot = resolve_robot(robot)
    order = learning_order(robot, suite=FRAMEWORK)
    dest = _copy_runs(run_root, order, robot, dest)
    shipped = load_shipped(robot)
    learned = [load_weights(dest / f"{t.name}.json", robot) for t in order]
    for ws in learned:
        if not (ws.base == shipped.base).all():
            raise UserError(f"{ws.meta.get('task')}: learned on another base than the shipped "
                            "combined.json (learn the framework's modules with --base "
                            "the shipped weights: make modules)")
    merged = merge_learned(shipped, [(t.learns, ws) for t, ws in
                                     zip(order, learned, strict=True)])
    merged.modules = {t.learns.name: merged.modules[t.learns.name] for t in order}
    flag = "" if robot.name == DEFAULT_ROBOT else f" ROBOT={robot.name}"
    merged.meta = {**merged.meta, "task": "modules",
                   "created_by": f"make modules{flag} (locoadapt learn "
                                 f"{'/'.join(t.name for t in order)} on the shipped base)"}
    return merged.save(dest / MODULES_FILE)


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "--modules":
        print(ship_modules(Path(sys.argv[2] if len(sys.argv) > 2 else "runs/modules"),
                           robot=sys.argv[3] if len(sys.argv) > 3 else None))
    else:
        print(ship(Path(sys.argv[1] if len(sys.argv) > 1 else "runs/weights"),
                   robot=sys.argv[2] if len(sys.argv) > 2 else None))
