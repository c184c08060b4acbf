"""Gymnasium environments (optional extra ``locoadapt[gym]``).

Importing this package registers ``"locoadapt/MorfWalk-v0"`` with Gymnasium when Gymnasium
is installed; without it the import still works and :class:`MorfWalkEnv` raises a clear
error on access. ``import locoadapt`` never needs Gymnasium.

    import gymnasium, locoadapt.envs
    env = gymnasium.make("locoadapt/MorfWalk-v0", render_mode="rgb_array")
"""

from __future__ import annotations

from typing import Any

from locoadapt.errors import UserError

WALK_ENV_ID = "locoadapt/MorfWalk-v0"

try:
    import gymnasium
except ImportError:  # optional extra
    gymnasium = None
else:
    if WALK_ENV_ID not in gymnasium.registry:
        gymnasium.register(id=WALK_ENV_ID, entry_point="locoadapt.envs.walk_env:MorfWalkEnv")


def __getattr__(name: str) -> Any:
    if name == "MorfWalkEnv":
        if gymnasium is None:
            raise UserError("the Gymnasium environments need gymnasium: install locoadapt[gym]")
        from locoadapt.envs.walk_env import MorfWalkEnv

        return MorfWalkEnv
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["WALK_ENV_ID", "MorfWalkEnv"]
