"""Recording of a batched rollout, tick by tick, into preallocated ``(n, T, ...)`` arrays."""

from __future__ import annotations

from dataclasses import fields

import numpy as np

from locoadapt.sim.sensors import Observation

OBSERVATION_FIELDS = tuple(f.name for f in fields(Observation))


class Recorder:
    """Stores every :class:`Observation` field plus named extras for ``n_ticks`` ticks.

    Arrays are allocated on the first :meth:`record` call from the shapes seen then.
    After the rollout, :attr:`data` maps each name to its ``(n_sims, n_ticks, ...)`` array
    (rows past the last recorded tick stay zero; :attr:`n_recorded` says how many).
    """

    def __init__(self, n_ticks: int, fields: tuple[str, ...] | None = None):
        self.n_ticks = int(n_ticks)
        self.fields = OBSERVATION_FIELDS if fields is None else tuple(fields)
        self.data: dict[str, np.ndarray] = {}
        self.n_recorded = 0

    def record(self, obs: Observation, **extras: np.ndarray) -> None:
        """Append one tick: every observation field plus ``extras`` (each (n, ...))."""
        k = self.n_recorded
        if k >= self.n_ticks:
            raise IndexError("recorder is full")
        items = [(name, getattr(obs, name)) for name in self.fields]
        items += list(extras.items())
        for name, value in items:
            value = np.asarray(value)
            buf = self.data.get(name)
            if buf is None:
                buf = np.zeros((value.shape[0], self.n_ticks) + value.shape[1:], value.dtype)
                self.data[name] = buf
            buf[:, k] = value
        self.n_recorded = k + 1

    def __getitem__(self, name: str) -> np.ndarray:
        return self.data[name][:, : self.n_recorded]

    def window(self, start_s: float, control_rate_hz: float) -> dict[str, np.ndarray]:
        """All recorded arrays from ``start_s`` on (the metrics window)."""
        k0 = min(int(round(start_s * control_rate_hz)), self.n_recorded)
        return {name: buf[:, k0 : self.n_recorded] for name, buf in self.data.items()}
