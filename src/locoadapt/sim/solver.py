"""MuJoCo solver options by name (``mjOption``): the friction cone, impratio, the
constraint solver, its iterations, line-search iterations and tolerance, set on a copy of
a compiled model. The physics studies (``convergence-study --variant``,
``physics-study``) change the physics through here."""

from __future__ import annotations

import copy
from typing import Any

import mujoco

CONES: dict[str, int] = {"elliptic": int(mujoco.mjtCone.mjCONE_ELLIPTIC),
                         "pyramidal": int(mujoco.mjtCone.mjCONE_PYRAMIDAL)}
SOLVERS: dict[str, int] = {"newton": int(mujoco.mjtSolver.mjSOL_NEWTON),
                           "cg": int(mujoco.mjtSolver.mjSOL_CG),
                           "pgs": int(mujoco.mjtSolver.mjSOL_PGS)}
NUMERIC_OPTIONS = ("impratio", "iterations", "ls_iterations", "tolerance")


def with_solver_options(model: mujoco.MjModel, cone: str | None = None,
                        solver: str | None = None, **numeric: Any) -> mujoco.MjModel:
    """A copy of ``model`` with the options given (None keeps the model's): ``cone`` one
    of :data:`CONES`, ``solver`` one of :data:`SOLVERS`, and any of
    :data:`NUMERIC_OPTIONS`."""
    unknown = set(numeric) - set(NUMERIC_OPTIONS)
    if unknown:
        raise ValueError(f"solver options: unknown {', '.join(sorted(unknown))}; expected "
                         f"cone, solver, {', '.join(NUMERIC_OPTIONS)}")
    m = copy.copy(model)
    if cone is not None:
        m.opt.cone = CONES[cone]
    if solver is not None:
        m.opt.solver = SOLVERS[solver]
    for k, v in numeric.items():
        if v is not None:
            setattr(m.opt, k, v)
    return m
