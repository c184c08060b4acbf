"""The MORF hexapod (Thor et al. 2018): 0.42 m, 4.2 kg, 18 Dynamixel XM430-W350 servos."""

from pathlib import Path

MJCF_PATH = Path(__file__).with_name("morf.xml")
