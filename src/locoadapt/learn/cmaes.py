"""CMA-ES baseline (Hansen's pycma, ask/tell) behind the PI^BB learner interface.

The same interface as :class:`locoadapt.learn.pibb.PIBB`, so that ``learn ... --optimizer
cmaes`` runs it with the same rollout budget (population size lambda = K rollouts per
iteration), the same rewards and the same seeds::

    es = CMAES(initial_mean, CMAESConfig(n_rollouts=8), rng)
    samples = es.ask()                      # (K, D) from N(m, sigma^2 C)
    es.tell(samples, rewards)               # rewards (K,) MAXIMISED (pycma minimises -R)

CMA-ES (Hansen & Ostermeier 2001; pycma's defaults: weighted recombination of the best
mu = K/2 samples, cumulative step-size adaptation, rank-one and rank-mu covariance
updates) adapts a full covariance matrix and the step size ``sigma``; PI^BB keeps an
isotropic exploration that decays by a fixed factor. The start is the same: mean 0 (the
'no prior' start) and ``sigma0`` = 0.04 rad, PI^BB's first-iteration standard deviation
(0.02 doubled). pycma's stopping criteria are disabled (the run has a fixed number of
iterations, as PI^BB's). Non-finite rewards count as the worst finite reward (as in
:func:`locoadapt.learn.pibb.reward_weights`).

Randomness: pycma draws through its ``randn`` option, here a numpy Generator seeded by
the caller (never numpy's global state). State: :meth:`CMAES.state_dict` holds the pickled
pycma object (with the Generator inside) as base64, so a restored run continues bit for
bit. Unpickling is restricted to pycma, numpy and this module's classes (a checkpoint
edited to load anything else is refused), but a checkpoint is still code-bearing data:
resume only runs you made.
"""

from __future__ import annotations

import base64
import io
import math
import pickle
import warnings
from dataclasses import asdict, dataclass, fields
from typing import Any

import numpy as np

STATE_KIND = "CMAES"
STATE_VERSION = 1

_SAFE_BUILTINS = frozenset({"dict", "list", "tuple", "set", "frozenset", "int", "float",
                            "complex", "bool", "str", "bytes", "bytearray", "slice", "range",
                            "object", "getattr"})
_SAFE_MODULE_PREFIXES = ("cma.", "numpy.", "locoadapt.learn.cmaes")
_SAFE_MODULES = frozenset({"cma", "numpy", "copyreg", "collections", "_codecs"})


@dataclass(frozen=True)
class CMAESConfig:
    """CMA-ES settings.

    Attributes:
        n_rollouts: lambda, samples per iteration (the rollout budget; PI^BB's K).
        sigma0: initial step size in parameter units (rad): PI^BB's first-iteration
            standard deviation, 0.02 x 2.
    """

    n_rollouts: int = 8
    sigma0: float = 0.04

    def __post_init__(self) -> None:
        n = self.n_rollouts
        if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 2:
            raise ValueError(f"CMAESConfig.n_rollouts: expected an integer >= 2, got {n!r}")
        s = self.sigma0
        if isinstance(s, bool) or not isinstance(s, int | float) or not math.isfinite(s) \
                or s <= 0:
            raise ValueError(f"CMAESConfig.sigma0: expected a finite number > 0, got {s!r}")

    @classmethod
    def from_dict(cls, d: Any) -> CMAESConfig:
        if not isinstance(d, dict):
            raise ValueError(f"CMAES state 'config': expected an object, got {type(d).__name__}")
        names = {f.name for f in fields(cls)}
        if set(d) != names:
            raise ValueError(f"CMAES state 'config': expected the fields {sorted(names)}, "
                             f"got {sorted(d)}")
        return cls(**d)


class GeneratorNormal:
    """pycma's ``randn(lam, n)`` from a numpy Generator (picklable, with its state)."""

    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = rng

    def __call__(self, lam: int, n: int) -> np.ndarray:
        return self.rng.standard_normal((int(lam), int(n)))


class _RestrictedUnpickler(pickle.Unpickler):
    def find_class(self, module: str, name: str) -> Any:
        ok = (module == "builtins" and name in _SAFE_BUILTINS) or module in _SAFE_MODULES \
            or module.startswith(_SAFE_MODULE_PREFIXES)
        if not ok:
            raise pickle.UnpicklingError(f"refused to load {module}.{name}")
        return super().find_class(module, name)


def _worst_as_finite(rewards: np.ndarray) -> np.ndarray:
    r = np.array(rewards, dtype=np.float64)
    finite = np.isfinite(r)
    r[~finite] = r[finite].min() if finite.any() else 0.0
    return r


class CMAES:
    """CMA-ES ask/tell optimiser (pycma) with :class:`~locoadapt.learn.pibb.PIBB`'s
    interface; rewards are MAXIMISED.

    Args:
        initial_mean: start mean (D,), finite.
        config: :class:`CMAESConfig`.
        seed: integer seed (>= 0) or a numpy Generator used (and advanced) directly.
    """

    def __init__(self, initial_mean: np.ndarray, config: CMAESConfig = CMAESConfig(),
                 seed: int | np.random.Generator = 0) -> None:
        import cma

        if not isinstance(config, CMAESConfig):
            raise ValueError(f"CMAES config: expected a CMAESConfig, got {type(config).__name__}")
        mean = np.array(initial_mean, dtype=np.float64)
        if mean.ndim != 1 or mean.size < 2 or not np.all(np.isfinite(mean)):
            raise ValueError(f"CMAES initial_mean: expected a finite 1-D array of at least 2 "
                             f"values, got shape {mean.shape}")
        if isinstance(seed, np.random.Generator):
            rng = seed
        elif isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
            raise ValueError(f"CMAES seed: expected an integer >= 0 or a Generator, got {seed!r}")
        else:
            rng = np.random.default_rng(int(seed))
        self._config = config
        opts = {"popsize": int(config.n_rollouts), "randn": GeneratorNormal(rng),
                "seed": np.nan, "verbose": -9, "verb_log": 0, "verb_disp": 0,
                "verb_time": False,
                # a fixed number of iterations, as PI^BB: no stopping rule
                "tolfun": 0, "tolfunhist": 0, "tolx": 0, "tolstagnation": 2**62,
                "tolflatfitness": 2**62, "tolfunrel": 0, "tolconditioncov": False}
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            self._es = cma.CMAEvolutionStrategy(mean, float(config.sigma0), opts)
        self._iteration = 0
        self._best_reward: float | None = None
        self._best_sample: np.ndarray | None = None

    @property
    def config(self) -> CMAESConfig:
        return self._config

    @property
    def dim(self) -> int:
        return int(self._es.N)

    @property
    def mean(self) -> np.ndarray:
        """Current distribution mean (D,), a copy."""
        return np.array(self._es.mean, dtype=np.float64)

    @property
    def std(self) -> float:
        """The step size sigma (parameter units)."""
        return float(self._es.sigma)

    @property
    def iteration(self) -> int:
        return self._iteration

    @property
    def best_reward(self) -> float | None:
        return self._best_reward

    @property
    def best_sample(self) -> np.ndarray | None:
        return None if self._best_sample is None else self._best_sample.copy()

    def ask(self) -> np.ndarray:
        """K new samples, a (K, D) array from N(mean, sigma^2 C)."""
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return np.array(self._es.ask(), dtype=np.float64)

    def tell(self, samples: np.ndarray, rewards: np.ndarray) -> None:
        """Update from the asked samples (K, D) and their rewards (K,), maximised."""
        x = np.array(samples, dtype=np.float64)
        r = np.array(rewards, dtype=np.float64).reshape(-1) if np.ndim(rewards) <= 1 else None
        if x.ndim != 2 or x.shape != (self._config.n_rollouts, self.dim):
            raise ValueError(f"CMAES.tell samples: expected shape "
                             f"({self._config.n_rollouts}, {self.dim}), got {x.shape}")
        if r is None or r.shape != (x.shape[0],):
            raise ValueError(f"CMAES.tell rewards: expected shape ({x.shape[0]},), "
                             f"got {np.shape(rewards)}")
        finite = np.isfinite(r)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            self._es.tell(list(x), list(-_worst_as_finite(r)))
        if finite.any():
            idx = int(np.flatnonzero(finite)[np.argmax(r[finite])])
            if self._best_reward is None or r[idx] > self._best_reward:
                self._best_reward = float(r[idx])
                self._best_sample = x[idx].copy()
        self._iteration += 1

    def state_dict(self) -> dict[str, Any]:
        """JSON-serialisable state (kind, version, config, mean and std for reading,
        iteration, best, and ``es``: the pickled pycma object, base64)."""
        return {
            "kind": STATE_KIND, "version": STATE_VERSION, "config": asdict(self._config),
            "mean": self.mean.tolist(), "std": self.std, "iteration": self._iteration,
            "best_reward": self._best_reward,
            "best_sample": None if self._best_sample is None else self._best_sample.tolist(),
            "es": base64.b64encode(pickle.dumps(self._es, protocol=4)).decode("ascii"),
        }

    @classmethod
    def from_state_dict(cls, d: Any) -> CMAES:
        """Restore an optimiser saved by :meth:`state_dict`; bad state raises ValueError."""
        if not isinstance(d, dict):
            raise ValueError(f"CMAES state: expected an object, got {type(d).__name__}")
        missing = [k for k in ("kind", "version", "config", "iteration", "es") if k not in d]
        if missing:
            raise ValueError(f"CMAES state: missing field(s) {missing}")
        if d["kind"] != STATE_KIND or d["version"] != STATE_VERSION:
            raise ValueError(f"CMAES state: expected kind {STATE_KIND!r} version "
                             f"{STATE_VERSION}, got {d['kind']!r} version {d['version']!r}")
        config = CMAESConfig.from_dict(d["config"])
        it = d["iteration"]
        if isinstance(it, bool) or not isinstance(it, int) or it < 0:
            raise ValueError(f"CMAES state 'iteration': expected an integer >= 0, got {it!r}")
        if not isinstance(d["es"], str):
            raise ValueError("CMAES state 'es': expected a base64 string")
        try:
            es = _RestrictedUnpickler(io.BytesIO(base64.b64decode(d["es"], validate=True))
                                      ).load()
        except Exception as err:  # noqa: BLE001 - any damage is one ValueError
            raise ValueError(f"CMAES state 'es': not a pycma state ({err})") from None
        import cma

        if not isinstance(es, cma.CMAEvolutionStrategy) or es.popsize != config.n_rollouts:
            raise ValueError("CMAES state 'es': not a pycma state of this config")
        self = cls.__new__(cls)
        self._config, self._es, self._iteration = config, es, it
        best_reward, best_sample = d.get("best_reward"), d.get("best_sample")
        if (best_reward is None) != (best_sample is None):
            raise ValueError("CMAES state: best_reward and best_sample must both be set or null")
        self._best_reward = None if best_reward is None else float(best_reward)
        self._best_sample = None if best_sample is None else np.asarray(best_sample, float)
        return self
