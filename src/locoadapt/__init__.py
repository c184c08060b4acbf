"""locoadapt: adaptive CPG-based legged locomotion (Thor, Strohmer & Manoonpong 2021).

Layers (each readable alone):

- :mod:`locoadapt.control` -- SO(2) CPG, RBF layer, CPG-RBF network, filters and the
  Dual Integral Learner. Pure numpy, vectorised over a leading ``(n_sims, ...)`` axis.
- :mod:`locoadapt.learn` -- PI^BB (ask/tell), batched rollouts, checkpoints.
- :mod:`locoadapt.robots` -- robot models (MJCF + constants).
- :mod:`locoadapt.sim` -- the 60 Hz batched MuJoCo loop, sensors and the servo model.
- :mod:`locoadapt.tasks` -- scenes, sensory pathways and reward terms.
"""

__version__ = "0.1.0"
