"""Dynamixel XM430-W350 servo model (FACTS.md section 2).

The servo runs in position mode with the built-in P controller. Its output torque follows
the DC motor's torque-speed line

    tau = tau_stall * u - (tau_stall / omega_0) * omega,    u = clip(e / e_full, -1, 1),

with ``e`` the position error, ``e_full`` the error at which the PWM saturates, ``tau_stall``
the stall torque and ``omega_0`` the no-load speed. In MuJoCo this is exactly a
``<position>`` actuator with ``kp = tau_stall / e_full`` and ``forcerange = +-tau_stall``
(the clipped first term) plus passive joint damping ``b = tau_stall / omega_0`` (the
back-EMF term, integrated implicitly by ``implicitfast``). Speed therefore saturates along
the torque-speed line, never at a hard cap: with no load and full PWM the joint settles at
``omega_0``; under load it is slower.

``motor_performance`` (1.0 nominal, 0.7 = 30% slower) scales the maximum speed at every
torque: the back-EMF damping becomes ``b / motor_performance``, so the speed reached for a
given torque is ``motor_performance`` times the nominal one while the stall torque is
unchanged. It is a per-simulation model field (``dof_damping``), so it can change in the
middle of a rollout without recompiling.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from locoadapt.robots.morf import constants as morf


@dataclass(frozen=True)
class ServoSpec:
    """Electrical and mechanical figures of one servo (output side of the gear train)."""

    stall_torque_nm: float = morf.stall_torque_nm
    no_load_speed_radps: float = morf.no_load_speed_radps
    full_pwm_error_rad: float = morf.full_pwm_error_rad
    armature_kgm2: float = morf.armature_kgm2
    frictionloss_nm: float = morf.frictionloss_nm

    @property
    def kp_nm_per_rad(self) -> float:
        """Position gain of the P controller in torque units (N m / rad)."""
        return self.stall_torque_nm / self.full_pwm_error_rad

    @property
    def damping_nms_per_rad(self) -> float:
        """Back-EMF damping, the slope of the torque-speed line (N m s / rad)."""
        return self.stall_torque_nm / self.no_load_speed_radps

    def damping_for(self, motor_performance: np.ndarray | float) -> np.ndarray:
        """Joint damping (N m s / rad) that gives ``motor_performance`` x the nominal speed."""
        perf = np.asarray(motor_performance, dtype=float)
        if np.any(perf <= 0) or not np.all(np.isfinite(perf)):
            raise ValueError("motor_performance must be finite and > 0")
        return self.damping_nms_per_rad / perf

    def torque(
        self,
        target_rad: np.ndarray,
        position_rad: np.ndarray,
        velocity_radps: np.ndarray,
        motor_performance: np.ndarray | float = 1.0,
    ) -> np.ndarray:
        """Net output torque (N m) of the torque-speed line model, elementwise.

        The same law MuJoCo integrates (without the small Coulomb friction term).
        """
        u = np.clip((np.asarray(target_rad) - position_rad) / self.full_pwm_error_rad, -1, 1)
        return self.stall_torque_nm * u - self.damping_for(motor_performance) * velocity_radps
