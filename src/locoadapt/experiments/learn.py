"""``locoadapt learn TASK``: PI^BB learning of the base pattern or a module (section 3.1).

All rollouts of an iteration, across all independent runs, go through one batched
:class:`~locoadapt.learn.rollout.MujocoBatchEngine` call. After every iteration the full
state (every optimizer's mean, std, iteration and RNG state, the episode RNG, progress rows
and pattern snapshots) is written atomically to ``DIR/checkpoint.json``; ``--resume``
continues from it and finishes with exactly the weights of an uninterrupted run.
"""

from __future__ import annotations

import csv
import json
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from locoadapt.control.controller import ControllerConfig
from locoadapt.control.network import weights_to_vector
from locoadapt.errors import UserError
from locoadapt.learn.checkpoint import load_checkpoint, save_checkpoint, save_json_atomic
from locoadapt.learn.pibb import PIBB, PIBBConfig
from locoadapt.learn.rollout import MujocoBatchEngine
from locoadapt.learn.weights import WeightSet, load_shipped, load_weights
from locoadapt.sim.simulation import SimulationConfig
from locoadapt.tasks import LEARNED_PART, get_task

SNAPSHOT_ITERATIONS = (0, 5, 10, 20, 40, 60, 80)


@dataclass(frozen=True)
class LearnConfig:
    """Everything needed to repeat a learning run (saved as ``config.json``)."""

    task: str
    iterations: int = 100
    rollouts: int = 8
    runs: int = 5
    seed: int = 0
    frequency_hz: float = 0.30
    base: str | None = None
    pibb: PIBBConfig = field(default_factory=PIBBConfig)

    def __post_init__(self) -> None:
        get_task(self.task)
        for name in ("iterations", "rollouts", "runs"):
            v = getattr(self, name)
            if not isinstance(v, int) or v < 1:
                raise UserError(f"--{name}: expected a positive integer, got {v}")
        if self.seed < 0:
            raise UserError(f"--seed: expected a non-negative integer, got {self.seed}")

    def to_json(self) -> dict[str, Any]:
        """JSON-serialisable dict (saved as config.json)."""
        d = asdict(self)
        d["pibb"] = asdict(self.pibb)
        return d


def _frozen_weights(cfg: LearnConfig) -> WeightSet:
    if cfg.task == "walk":
        return WeightSet.zeros()
    return load_weights(cfg.base) if cfg.base else load_shipped()


def make_engine(cfg: LearnConfig, threads: int = 0) -> MujocoBatchEngine:
    """The batched rollout engine for ``cfg``'s task, with the frozen weights it needs."""
    return MujocoBatchEngine(
        task=get_task(cfg.task),
        learned=LEARNED_PART[cfg.task],
        frozen=_frozen_weights(cfg),
        controller=ControllerConfig(frequency_hz=cfg.frequency_hz),
        sim=SimulationConfig(n_threads=threads),
    )


def _initial_mean(cfg: LearnConfig) -> np.ndarray:
    """The 'no prior' start: all weights zero (the standing pose) for the base and for
    modules alike."""
    return np.zeros(60)


class Learner:
    """Runs ``cfg.runs`` independent PI^BB runs in lock-step; checkpoints to ``out_dir``."""

    def __init__(self, cfg: LearnConfig, out_dir: Path, threads: int = 0, resume: bool = False):
        self.cfg, self.out = cfg, Path(out_dir)
        self.out.mkdir(parents=True, exist_ok=True)
        state = load_checkpoint(self.out)
        if state is not None and not resume:
            raise UserError(f"{self.out} already holds a learning run; pass --resume to continue "
                            f"it or choose another --out")
        self.engine = make_engine(cfg, threads)
        seqs = np.random.SeedSequence(cfg.seed).spawn(cfg.runs + 1)
        if state is None:
            pcfg = PIBBConfig(**{**asdict(cfg.pibb), "n_rollouts": cfg.rollouts})
            self.opts = [PIBB(_initial_mean(cfg), pcfg, np.random.default_rng(s))
                         for s in seqs[:-1]]
            self.episode_rng = np.random.default_rng(seqs[-1])
            self.rows: list[dict[str, float]] = []
            self.snapshots: dict[str, list[list[float]]] = {}
            save_json_atomic(self.out / "config.json", cfg.to_json())
        else:
            saved = state["config"]
            if saved != json.loads(json.dumps(cfg.to_json())):
                raise UserError(f"{self.out}/config.json: the run there used other settings "
                                f"({_diff(saved, cfg.to_json())}); resume with the same options")
            self.opts = [PIBB.from_state_dict(s) for s in state["optimizers"]]
            self.episode_rng = np.random.default_rng()
            self.episode_rng.bit_generator.state = state["episode_rng"]
            self.rows = state["rows"]
            self.snapshots = state["snapshots"]

    @property
    def iteration(self) -> int:
        """Iterations completed so far (the same for every run)."""
        return self.opts[0].iteration

    def step(self) -> dict[str, float]:
        """One iteration of every run: ask, one batched evaluation, tell."""
        it = self.iteration
        if it in SNAPSHOT_ITERATIONS:
            self.snapshots[str(it)] = [o.mean.tolist() for o in self.opts]
        samples = [o.ask() for o in self.opts]
        res = self.engine.evaluate(np.concatenate(samples), self.episode_rng)
        k = self.cfg.rollouts
        for r, (opt, s) in enumerate(zip(self.opts, samples, strict=True)):
            sl = slice(r * k, (r + 1) * k)
            opt.tell(s, res.rewards[sl])
            row = {"run": r, "iteration": it,
                   "reward_mean": float(np.mean(res.rewards[sl])),
                   "reward_std": float(np.std(res.rewards[sl])),
                   "reward_max": float(np.max(res.rewards[sl])),
                   "reward_min": float(np.min(res.rewards[sl]))}
            row.update({f"term_{n}": float(np.mean(v[sl])) for n, v in res.terms.items()})
            self.rows.append(row)
        self.save()
        return {"iteration": it, "reward_mean": float(np.mean(res.rewards))}

    def save(self) -> None:
        """Write checkpoint.json (atomically) and progress.csv."""
        save_checkpoint(self.out, {
            "config": self.cfg.to_json(),
            "optimizers": [o.state_dict() for o in self.opts],
            "episode_rng": self.episode_rng.bit_generator.state,
            "rows": self.rows,
            "snapshots": self.snapshots,
        })
        write_progress_csv(self.out / "progress.csv", self.rows)

    def finish(self) -> WeightSet:
        """Evaluate every run's final mean on the same seeded episodes, keep the best run's
        weights as ``weights.json`` (merged with the frozen ones)."""
        means = np.array([o.mean for o in self.opts])
        self.snapshots[str(self.iteration)] = means.tolist()
        reps = 4
        rng = np.random.default_rng(np.random.SeedSequence([self.cfg.seed, 99]))
        res = self.engine.evaluate(np.repeat(means, reps, axis=0), rng)
        final = res.rewards.reshape(len(self.opts), reps).mean(axis=1)
        best = int(np.argmax(final))
        part = LEARNED_PART[self.cfg.task]
        learned = means[best].reshape(20, 3)
        ws = self.engine.frozen.merged(WeightSet(learned, {part: learned}), (part,))
        ws.meta = {"task": self.cfg.task, "seed": self.cfg.seed, "best_run": best,
                   "sigma2": 0.04, "learning_frequency_hz": self.cfg.frequency_hz,
                   "final_reward_per_run": final.tolist(),
                   "created_by": _command_line(self.cfg)}
        ws.save(self.out / "weights.json")
        self.save()
        return ws


def _diff(a: dict, b: dict) -> str:
    keys = [k for k in set(a) | set(b) if a.get(k) != b.get(k)]
    return ", ".join(f"{k}: {a.get(k)!r} there vs {b.get(k)!r} now" for k in sorted(keys))


def _command_line(cfg: LearnConfig) -> str:
    s = (f"locoadapt learn {cfg.task} --iterations {cfg.iterations} --rollouts {cfg.rollouts} "
         f"--runs {cfg.runs} --seed {cfg.seed}")
    return s + (f" --base {cfg.base}" if cfg.base else "")


def write_progress_csv(path: Path, rows: list[dict[str, float]]) -> None:
    """Write the progress rows (one per run and iteration) atomically."""
    if not rows:
        return
    tmp = path.with_suffix(".csv.tmp")
    with tmp.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    tmp.replace(path)


def run_learning(cfg: LearnConfig, out_dir: Path, threads: int = 0, resume: bool = False,
                 progress: bool = True, plots: bool = True) -> WeightSet:
    """Learn, checkpointing every iteration; Ctrl-C stops cleanly (the checkpoint of the
    last finished iteration stays) and says how to resume."""
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    learner = Learner(cfg, out_dir, threads, resume)
    t0 = time.perf_counter()
    try:
        with Progress(TextColumn("[bold]learn {task.fields[name]}"), BarColumn(),
                      TextColumn("{task.completed}/{task.total} it"),
                      TextColumn("reward {task.fields[reward]}"), TimeElapsedColumn(),
                      disable=not progress, transient=False) as bar:
            job = bar.add_task("learn", total=cfg.iterations, completed=learner.iteration,
                               name=cfg.task, reward="-")
            while learner.iteration < cfg.iterations:
                info = learner.step()
                bar.update(job, completed=learner.iteration, reward=f"{info['reward_mean']:.3f}")
    except KeyboardInterrupt:
        raise UserError(
            f"interrupted after iteration {learner.iteration}; resume with: "
            f"{_command_line(cfg)} --out {out_dir} --resume") from None
    weights = learner.finish()
    (Path(out_dir) / "timing.json").write_text(json.dumps(
        {"wall_s_this_session": time.perf_counter() - t0,
         "simulated_s_total": cfg.runs * cfg.rollouts * cfg.iterations
         * get_task(cfg.task).duration_s}, indent=2))
    if plots:
        from locoadapt.experiments.plots import learning_figures

        learning_figures(Path(out_dir), learner.rows, learner.snapshots, cfg)
    return weights


def learned_vector(ws: WeightSet, task: str) -> np.ndarray:
    """The (60,) parameter vector a task learns, taken from a weight set."""
    part = LEARNED_PART[task]
    return weights_to_vector(ws.base if part == "base" else ws.module(part))
