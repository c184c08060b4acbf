"""The robots' servos, each figure written once: the Dynamixel XM430-W350 at 12 V.

MORF (:mod:`locoadapt.robots.morf.constants`, FACTS.md section 2) and the quadruped
(:mod:`locoadapt.robots.quadruped.constants`) both use this servo; their constants take the
figures from here, and :meth:`ServoDatasheet.spec` turns them into the one DC-motor model
(:class:`~locoadapt.robots.spec.ServoSpec`) of the MJCF actuator and the electrical power.
"""

from __future__ import annotations

from dataclasses import dataclass

from locoadapt.robots.spec import ServoSpec


@dataclass(frozen=True)
class ServoDatasheet:
    """A servo's figures (output shaft, at ``supply_voltage_v``).

    Attributes:
        model: the servo's name.
        supply_voltage_v: supply voltage the figures are given at (V).
        stall_torque_nm: torque at full PWM and zero speed (N m).
        no_load_speed_radps: speed at full PWM and zero torque (rad/s).
        stall_current_a: current at stall (A).
        standby_current_a: current of an idle servo, its electronics (A).
        full_pwm_error_rad: position error at which the built-in P controller saturates
            the PWM (rad).
        armature_kgm2: rotor inertia reflected to the output (kg m^2).
        frictionloss_nm: Coulomb friction of the gear train at the output (N m).
    """

    model: str
    supply_voltage_v: float
    stall_torque_nm: float
    no_load_speed_radps: float
    stall_current_a: float
    standby_current_a: float
    full_pwm_error_rad: float
    armature_kgm2: float
    frictionloss_nm: float

    @property
    def winding_resistance_ohm(self) -> float:
        """R = V / I_stall: at stall the winding alone limits the current."""
        return self.supply_voltage_v / self.stall_current_a

    @property
    def torque_constant_nm_per_a(self) -> float:
        """Kt = tau_stall / I_stall: output torque per ampere, gear losses included."""
        return self.stall_torque_nm / self.stall_current_a

    @property
    def back_emf_constant_vs_per_rad(self) -> float:
        """Ke = V / omega_no_load: at no load the back-EMF meets the supply."""
        return self.supply_voltage_v / self.no_load_speed_radps

    def spec(self) -> ServoSpec:
        """The DC-motor model of this servo (R, Kt, Ke from the figures above)."""
        return ServoSpec(
            supply_voltage_v=self.supply_voltage_v,
            winding_resistance_ohm=self.winding_resistance_ohm,
            torque_constant_nm_per_a=self.torque_constant_nm_per_a,
            back_emf_constant_vs_per_rad=self.back_emf_constant_vs_per_rad,
            full_pwm_error_rad=self.full_pwm_error_rad,
            armature_kgm2=self.armature_kgm2,
            frictionloss_nm=self.frictionloss_nm,
            standby_current_a=self.standby_current_a,
        )


XM430_W350 = ServoDatasheet(
    model="Dynamixel XM430-W350",
    supply_voltage_v=12.0,
    stall_torque_nm=4.1,
    no_load_speed_radps=4.8,
    stall_current_a=2.3,
    standby_current_a=0.04,
    full_pwm_error_rad=0.22,
    armature_kgm2=0.045,
    frictionloss_nm=0.03,
)
"""Dynamixel XM430-W350 at 12 V (ROBOTIS e-Manual, XM430-W350 specifications; FACTS.md
section 2): stall torque 4.1 N m, no-load speed 46 rpm = 4.8 rad/s, stall current 2.3 A.
Not on the datasheet, this project's estimates: the standby current 0.04 A (the
electronics), the full-PWM error 0.22 rad, the reflected armature 0.045 kg m^2 and the gear
friction 0.03 N m."""
