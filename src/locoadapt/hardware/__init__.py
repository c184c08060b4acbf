"""The real MORF and its stand-ins: Dynamixel Protocol 2.0, a bus emulator, the back end.

Modules (none needs ``dynamixel_sdk`` to import except where noted):

- :mod:`~locoadapt.hardware.protocol`: Protocol 2.0 packets, CRC, byte stuffing.
- :mod:`~locoadapt.hardware.control_table`: XM430-W350 control table and units.
- :mod:`~locoadapt.hardware.calibration`: the robot calibration file, joint limits.
- :mod:`~locoadapt.hardware.servo_model`: the project's servo model; ``ServoModelPlant``.
- :mod:`~locoadapt.hardware.emulator`: an emulated bus of 18 XM430s on a pty
  (``locoadapt emulate --mode servo|mujoco``).
- :mod:`~locoadapt.hardware.dynamixel`: ``DynamixelPlant``, the back end over
  ``dynamixel_sdk`` (the ``hardware`` extra).
- :mod:`~locoadapt.hardware.guardian`: the process that turns torque off when a run dies
  (``kill -9``, a crash).
- :mod:`~locoadapt.hardware.scan`: find the servos on a bus.
- :mod:`~locoadapt.hardware.pacing`: the 60 Hz real-time pacer.
- :mod:`~locoadapt.hardware.plant`: the observation / status types both plants return.
- :mod:`~locoadapt.hardware.compare`: bus versus direct servo model, joint by joint.
- :mod:`~locoadapt.hardware.cli`: plain functions for the CLI.

Everything this package needs from the rest of locoadapt goes through
:mod:`locoadapt.hardware._robot`.
"""
