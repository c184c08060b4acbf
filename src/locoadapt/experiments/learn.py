"""``locoadapt learn TASK``: PI^BB learning of the base pattern or a module (section 3.1).

All rollouts of an iteration, across all independent runs, go through one batched
:class:`~locoadapt.learn.rollout.MujocoBatchEngine` call. After every iteration the full
state (every optimizer's mean, std, iteration and RNG state, the episode RNG, progress rows
and pattern snapshots) is written atomically to ``DIR/checkpoint.json``; ``--resume``
continues from it and finishes with exactly the weights of an uninterrupted run.
"""

from __future__ import annotations

import csv
import io
import sys
import time
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from locoadapt import metrics
from locoadapt.control.controller import ControllerConfig
from locoadapt.errors import Interrupted, UserError
from locoadapt.io import (
    atomic_files,
    deferred_interrupts,
    load_json,
    save_json_atomic,
    write_text_atomic,
)
from locoadapt.learn.checkpoint import (
    CHECKPOINT_NAME,
    has_checkpoint,
    load_checkpoint_recovering,
    save_checkpoint,
)
from locoadapt.learn.cmaes import CMAES, CMAESConfig
from locoadapt.learn.pibb import PIBB, PIBBConfig
from locoadapt.learn.rollout import MujocoBatchEngine
from locoadapt.learn.weights import WeightSet, load_shipped, load_weights
from locoadapt.robots import DEFAULT_ROBOT, robot_names
from locoadapt.schema import Reader
from locoadapt.sim.simulation import SimulationConfig
from locoadapt.tasks import Task, get_task

SNAPSHOT_ITERATIONS = (0, 5, 10, 20, 40, 60, 80)


@dataclass(frozen=True)
class Optimizer:
    """A learner behind the PI^BB ask/tell interface (``ask``, ``tell``, ``mean``,
    ``iteration``, ``config.n_rollouts``, ``state_dict`` / ``from_state_dict``)."""

    label: str
    make: Callable[[np.ndarray, LearnConfig, np.random.Generator], Any]
    restore: Callable[[Any], Any]


OPTIMIZERS: Mapping[str, Optimizer] = {
    "pibb": Optimizer(
        "PI^BB",
        lambda mean, cfg, rng: PIBB(
            mean, PIBBConfig(**{**asdict(cfg.pibb), "n_rollouts": cfg.rollouts}), rng),
        PIBB.from_state_dict),
    "cmaes": Optimizer(
        "CMA-ES", lambda mean, cfg, rng: CMAES(mean, CMAESConfig(n_rollouts=cfg.rollouts), rng),
        CMAES.from_state_dict),
}
"""``learn --optimizer NAME``: the same rollout budget (K samples per iteration), rewards
and seeds for every optimizer."""

FREQUENCY_ADAPTATIONS = ("fixed", "dil")
"""``learn --frequency-adaptation``: ``fixed`` (the paper: the CPG at ``frequency_hz``,
0.30 Hz, throughout), ``dil`` (the DIL with the robot's calibration adapts the CPG from
``frequency_hz`` during every rollout)."""

_OPTIONAL_FIELDS = {"optimizer": "pibb", "frequency_adaptation": "fixed", "robot": DEFAULT_ROBOT}
"""Run-config fields written only when not at these defaults (older files lack them)."""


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
    optimizer: str = "pibb"
    frequency_adaptation: str = "fixed"
    robot: str = DEFAULT_ROBOT

    def __post_init__(self) -> None:
        if self.robot not in robot_names():
            raise UserError(f"--robot: expected one of {', '.join(robot_names())}, got "
                            f"{self.robot!r}")
        if not get_task(self.task, self.robot).learnable:
            raise UserError(f"task {self.task!r} is not a learning task")
        if self.optimizer not in OPTIMIZERS:
            raise UserError(f"--optimizer: expected one of {', '.join(OPTIMIZERS)}, got "
                            f"{self.optimizer!r}")
        if self.frequency_adaptation not in FREQUENCY_ADAPTATIONS:
            raise UserError(f"--frequency-adaptation: expected one of "
                            f"{', '.join(FREQUENCY_ADAPTATIONS)}, got "
                            f"{self.frequency_adaptation!r}")
        if self.optimizer == "cmaes" and self.rollouts < 2:
            raise UserError("--rollouts: CMA-ES needs at least 2 rollouts per iteration")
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
        for key, default in _OPTIONAL_FIELDS.items():
            if d[key] == default:
                del d[key]
        return d

    @classmethod
    def from_json(cls, d: Any, source: str) -> LearnConfig:
        """The run config of a parsed ``config.json`` (or a checkpoint's ``config``),
        validated strictly: every field present, of its type and range, nothing else
        (one :class:`UserError` naming ``source`` and the field)."""
        return read_run_config(Reader(source), d, "")


_PIBB_FIELDS = ("n_rollouts", "h", "sigma", "first_iteration_factor", "decay")


def read_run_config(r: Reader, d: Any, path: str) -> LearnConfig:
    """:meth:`LearnConfig.from_json` with the field paths below ``path``."""
    from locoadapt.tasks import learnable_tasks

    def at(key: str) -> str:
        return f"{path}.{key}" if path else key

    r.obj(d, path, ("task", "iterations", "rollouts", "runs", "seed", "frequency_hz", "base",
                    "pibb"), tuple(_OPTIONAL_FIELDS))
    tasks = sorted(learnable_tasks())
    if d["task"] not in tasks:
        r.fail(at("task"), f"a learning task ({', '.join(tasks)})", d["task"])
    counts = {k: r.integer(d[k], at(k), ge=1) for k in ("iterations", "rollouts", "runs")}
    seed = r.integer(d["seed"], at("seed"), ge=0)
    freq = r.number(d["frequency_hz"], at("frequency_hz"), gt=0, lt=30, what="Hz")
    base = None if d["base"] is None else r.string(d["base"], at("base"), max_length=4096)
    pd = r.obj(d["pibb"], at("pibb"), _PIBB_FIELDS)
    pibb_kw: dict[str, Any] = {"n_rollouts": r.integer(pd["n_rollouts"], at("pibb.n_rollouts"),
                                                       ge=1)}
    for key in ("h", "sigma", "first_iteration_factor"):
        pibb_kw[key] = r.number(pd[key], at(f"pibb.{key}"), gt=0)
    pibb_kw["decay"] = r.number(pd["decay"], at("pibb.decay"), gt=0, le=1)
    choices = {"optimizer": tuple(OPTIMIZERS), "frequency_adaptation": FREQUENCY_ADAPTATIONS,
               "robot": robot_names()}
    extra = {}
    for key, default in _OPTIONAL_FIELDS.items():
        value = d.get(key, default)
        if value not in choices[key]:
            r.fail(at(key), f"one of {', '.join(choices[key])}", value)
        extra[key] = value
    return LearnConfig(task=d["task"], seed=seed, frequency_hz=freq, base=base,
                       pibb=PIBBConfig(**pibb_kw), **counts, **extra)


def _frozen_weights(task: Task, cfg: LearnConfig) -> WeightSet:
    """The weights a learning run keeps fixed: none for the base (the 'no prior' start),
    the base (given, or shipped) while learning a module."""
    if task.learns is None:
        return WeightSet.zeros(robot=task.robot)
    return load_weights(cfg.base, task.robot) if cfg.base else load_shipped(task.robot)


def make_engine(cfg: LearnConfig, threads: int = 0) -> MujocoBatchEngine:
    """The batched rollout engine for ``cfg``'s task, with the frozen weights it needs."""
    task = get_task(cfg.task, cfg.robot)
    if cfg.frequency_adaptation == "dil":
        controller = ControllerConfig(frequency_hz=cfg.frequency_hz, adapt_frequency=True,
                                      dil=task.robot.dil,
                                      control_rate_hz=task.robot.control_rate_hz)
    else:
        controller = ControllerConfig(frequency_hz=cfg.frequency_hz)
    return MujocoBatchEngine(
        task=task,
        frozen=_frozen_weights(task, cfg),
        controller=controller,
        sim=SimulationConfig(n_threads=threads),
        common_draws=True,      # the rollouts of an iteration face the same episode
    )


class Learner:
    """Runs ``cfg.runs`` independent PI^BB runs in lock-step; checkpoints to ``out_dir``."""

    def __init__(self, cfg: LearnConfig, out_dir: Path, threads: int = 0, resume: bool = False,
                 engine: Callable[[MujocoBatchEngine], Any] | None = None):
        """``engine``: wraps the batched engine into the one rollouts go to (e.g. a
        back end's :meth:`~locoadapt.parallel.Backend.rollout_engine`, which must give the
        same rewards and keep ``task`` and ``frozen``); None runs them here."""
        self.cfg, self.out = cfg, Path(out_dir)
        if has_checkpoint(self.out) and not resume:
            raise UserError(f"{self.out} already holds a learning run; pass --resume to continue "
                            f"it or choose another --out")
        if resume and not has_checkpoint(self.out):
            raise UserError(f"--resume: {self.out} holds no learning run to resume (no "
                            f"{CHECKPOINT_NAME}); leave out --resume to start one there")
        state, self.note = load_checkpoint_recovering(self.out, self._validated)
        self.out.mkdir(parents=True, exist_ok=True)
        self.engine = make_engine(cfg, threads)
        if engine is not None:
            self.engine = engine(self.engine)
        seqs = np.random.SeedSequence(cfg.seed).spawn(cfg.runs + 1)
        if state is None:
            make = OPTIMIZERS[cfg.optimizer].make
            # the 'no prior' start: all weights zero (the standing pose), base and modules
            dim = self.engine.frozen.base.size
            self.opts = [make(np.zeros(dim), cfg, np.random.default_rng(s)) for s in seqs[:-1]]
            self.episode_rng = np.random.default_rng(seqs[-1])
            self.rows: list[dict[str, float]] = []
            self.snapshots: dict[str, list[list[float]]] = {}
        else:
            self.opts, self.episode_rng = state["optimizers"], state["episode_rng"]
            self.rows = state["rows"]
            self.snapshots = state["snapshots"]
            self._check_config_file()

    def _validated(self, state: dict[str, Any], path: Path) -> dict[str, Any]:
        """A loaded checkpoint checked field by field against this run (one UserError
        naming the file and the field); optimizers and the episode RNG restored."""
        cfg = self.cfg
        r = Reader(f"checkpoint file {path}")
        r.obj(state, "", ("config", "optimizers", "episode_rng", "rows", "snapshots"))
        saved = read_run_config(r, state["config"], "config")
        if saved != cfg:
            raise UserError(f"{path}: the run there used other settings "
                            f"({_diff(saved.to_json(), cfg.to_json())}); resume with the same "
                            "options")
        task = get_task(cfg.task, cfg.robot)
        dim = ControllerConfig().n_kernels * task.robot.n_joint_types
        items = r.list(state["optimizers"], "optimizers", length=cfg.runs,
                       what="optimizer states (one per run)")
        opts = []
        optimizer = OPTIMIZERS[cfg.optimizer]
        for i, d in enumerate(items):
            try:
                opt = optimizer.restore(d)
            except (ValueError, TypeError, KeyError) as err:
                r.error(f"optimizers[{i}]",
                        f"not a valid {optimizer.label} state ({_one_line(err)})")
            if opt.mean.shape != (dim,):
                r.fail(f"optimizers[{i}].mean", f"a list of {dim} numbers", d.get("mean"))
            if not np.all(np.isfinite(opt.mean)):
                r.fail(f"optimizers[{i}].mean", "finite numbers", d.get("mean"))
            if opt.config.n_rollouts != cfg.rollouts:
                r.fail(f"optimizers[{i}].config.n_rollouts", f"{cfg.rollouts} (--rollouts)",
                       opt.config.n_rollouts)
            if opt.iteration != (opts[0].iteration if opts else opt.iteration) or \
                    opt.iteration > cfg.iterations:
                r.fail(f"optimizers[{i}].iteration", "the same iteration for every run, at "
                       f"most {cfg.iterations}", opt.iteration)
            opts.append(opt)
        rng = np.random.default_rng()
        rng_state = r.obj(state["episode_rng"], "episode_rng",
                          ("bit_generator", "state"), ("has_uint32", "uinteger"))
        if rng_state["bit_generator"] != type(rng.bit_generator).__name__:
            r.fail("episode_rng.bit_generator", f'"{type(rng.bit_generator).__name__}"',
                   rng_state["bit_generator"])
        try:
            rng.bit_generator.state = rng_state
        except (ValueError, TypeError, KeyError, OverflowError) as err:
            r.error("episode_rng", f"not a valid random generator state ({_one_line(err)})")
        iteration = opts[0].iteration
        rows = r.list(state["rows"], "rows", length=cfg.runs * iteration,
                      what=f"progress rows (runs x iterations = {cfg.runs} x {iteration})")
        for i, row in enumerate(rows):
            if not isinstance(row, dict) or not row:
                r.fail(f"rows[{i}]", "an object of numbers", row)
            for k, v in row.items():
                r.number(v, f"rows[{i}].{k}")
        snaps = state["snapshots"]
        if not isinstance(snaps, dict):
            r.fail("snapshots", "an object mapping iterations to the runs' means", snaps)
        for k, v in snaps.items():
            if not k.isdigit() or int(k) > iteration:
                r.fail(f"snapshots.{k}", f"an iteration 0..{iteration} as key", k)
            for j, mean in enumerate(r.list(v, f"snapshots.{k}", length=cfg.runs,
                                            what="means (one per run)")):
                r.vector(mean, f"snapshots.{k}[{j}]", dim)
        return {"optimizers": opts, "episode_rng": rng, "rows": rows, "snapshots": snaps}

    def _check_config_file(self) -> None:
        """On resume: ``config.json`` (if there) must be a valid run config of this run."""
        path = self.out / "config.json"
        if not path.exists():
            return
        saved = LearnConfig.from_json(load_json(path, "run config"), f"run config file {path}")
        if saved != self.cfg:
            raise UserError(f"run config file {path}: the run there used other settings "
                            f"({_diff(saved.to_json(), self.cfg.to_json())}); resume with the "
                            "same options")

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
            row.update({f"term_{n}_std": float(np.std(v[sl])) for n, v in res.terms.items()})
            row["term_instability_at_cap"] = float(
                np.mean(res.terms["instability"][sl] >= metrics.INSTABILITY_CAP))
            self.rows.append(row)
        self.save()
        return {"iteration": it, "reward_mean": float(np.mean(res.rewards))}

    def save(self) -> None:
        """Write checkpoint.json (atomically, the previous one kept), config.json and
        progress.csv."""
        with deferred_interrupts():     # the three files agree, whenever Ctrl-C comes
            save_json_atomic(self.out / "config.json", self.cfg.to_json())
            save_checkpoint(self.out, {
                "config": self.cfg.to_json(),
                "optimizers": [o.state_dict() for o in self.opts],
                "episode_rng": self.episode_rng.bit_generator.state,
                "rows": self.rows,
                "snapshots": self.snapshots,
            })
            write_progress_csv(self.out / "progress.csv", self.rows)

    def finish(self) -> WeightSet:
        """Evaluate every run's final mean on the same 4 seeded episodes (4 batches, one
        rollout of every run in each; with common draws, e.g. one steering target per
        batch, every run meets the same 4 targets), keep the best run's weights as
        ``weights.json`` (merged with the frozen ones)."""
        means = np.array([o.mean for o in self.opts])
        self.snapshots[str(self.iteration)] = means.tolist()
        reps = 4
        rng = np.random.default_rng(np.random.SeedSequence([self.cfg.seed, 99]))
        final = np.mean([self.engine.evaluate(means, rng).rewards for _ in range(reps)], axis=0)
        best = int(np.argmax(final))
        frozen = self.engine.frozen
        learned = means[best].reshape(frozen.base.shape)
        learns = self.engine.task.learns
        if learns is None:
            ws = frozen.merged(WeightSet(learned, robot=frozen.robot), base=True)
        else:
            ws = frozen.merged(WeightSet(frozen.base, {learns.name: learned}, robot=frozen.robot),
                               modules=(learns,))
        ws.meta = {"task": self.cfg.task, "seed": self.cfg.seed, "best_run": best,
                   # the network's (RBF variance, sampling frequency of the RBF means), not
                   # the CPG's run frequency: those are what the weights belong to
                   "sigma2": self.engine.controller.sigma2,
                   "learning_frequency_hz": self.engine.controller.learning_frequency_hz,
                   "final_reward_per_run": final.tolist(),
                   "created_by": _command_line(self.cfg)}
        ws.save(self.out / "weights.json")
        self.save()
        return ws


def _one_line(err: BaseException) -> str:
    text = " ".join(str(err).split())
    return text if len(text) <= 200 else text[:197] + "..."


def _diff(a: dict, b: dict) -> str:
    keys = [k for k in set(a) | set(b) if a.get(k) != b.get(k)]
    return ", ".join(f"{k}: {a.get(k)!r} there vs {b.get(k)!r} now" for k in sorted(keys))


def _command_line(cfg: LearnConfig) -> str:
    s = (f"locoadapt learn {cfg.task} --iterations {cfg.iterations} --rollouts {cfg.rollouts} "
         f"--runs {cfg.runs} --seed {cfg.seed}")
    s += f" --base {cfg.base}" if cfg.base else ""
    s += f" --optimizer {cfg.optimizer}" if cfg.optimizer != "pibb" else ""
    if cfg.frequency_adaptation != "fixed":
        s += f" --frequency-adaptation {cfg.frequency_adaptation}"
    return s


def write_progress_csv(path: Path, rows: list[dict[str, float]]) -> None:
    """Write the progress rows (one per run and iteration) atomically."""
    if not rows:
        return
    buf = io.StringIO(newline="")
    w = csv.DictWriter(buf, fieldnames=list(rows[0]))
    w.writeheader()
    w.writerows(rows)
    write_text_atomic(path, buf.getvalue())


def run_learning(cfg: LearnConfig, out_dir: Path, threads: int = 0, resume: bool = False,
                 progress: bool = True, plots: bool = True,
                 engine: Callable[[MujocoBatchEngine], Any] | None = None) -> WeightSet:
    """Learn, checkpointing every iteration; Ctrl-C stops cleanly (the checkpoint of the
    last finished iteration stays) with :class:`Interrupted` saying how to resume; a
    resumed run whose checkpoint was unusable but whose previous one was fine says so on
    stderr."""
    learner = Learner(cfg, out_dir, threads, resume, engine=engine)
    if learner.note:
        print(f"locoadapt: note: {learner.note}", file=sys.stderr)
    t0 = time.perf_counter()
    try:
        return _learn(learner, cfg, Path(out_dir), progress, plots, t0)
    except KeyboardInterrupt:
        done = learner.iteration
        if not done and not has_checkpoint(out_dir):
            raise Interrupted(f"before the first iteration finished, nothing was kept; start "
                              f"again with: {_command_line(cfg)} --out {out_dir}") from None
        raise Interrupted(f"the checkpoint of iteration {done} of {cfg.iterations} is kept; "
                          f"resume with: {_command_line(cfg)} --out {out_dir} --resume"
                          ) from None


def _learn(learner: Learner, cfg: LearnConfig, out_dir: Path, progress: bool, plots: bool,
           t0: float) -> WeightSet:
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    with Progress(TextColumn("[bold]learn {task.fields[name]}"), BarColumn(),
                  TextColumn("{task.completed}/{task.total} it"),
                  TextColumn("reward {task.fields[reward]}"), TimeElapsedColumn(),
                  disable=not progress, transient=False) as bar:
        job = bar.add_task("learn", total=cfg.iterations, completed=learner.iteration,
                           name=cfg.task, reward="-")
        while learner.iteration < cfg.iterations:
            info = learner.step()
            bar.update(job, completed=learner.iteration, reward=f"{info['reward_mean']:.3f}")
    weights = learner.finish()
    save_json_atomic(Path(out_dir) / "timing.json", {
        "wall_s_this_session": time.perf_counter() - t0,
        "simulated_s_total": cfg.runs * cfg.rollouts * cfg.iterations
        * get_task(cfg.task, cfg.robot).duration_s})
    if plots:
        from locoadapt.experiments.plots import learning_figures

        with atomic_files(out_dir) as tmp:
            learning_figures(tmp, learner.rows, learner.snapshots, cfg,
                             base_pattern=learner.engine.task.learns is None)
    return weights
