"""Neural control: pure numpy, never imports mujoco.

Every controller object is vectorised over a leading batch axis ``(n_sims, ...)`` so one
call drives all simulations of a PI^BB iteration.
"""
