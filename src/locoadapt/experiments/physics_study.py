"""Physics cost against fidelity (issue 9, item 0): which MuJoCo setting to learn with.

Second version. The first (``runs/physics_study/results_v1.*``) screened 24 settings
(timestep, solver iterations / line-search iterations / tolerance, friction cone,
impratio, solver type) and found that every cheaper one moved the slippage figures far
beyond 5%, but also that those figures could not decide: a few slipping samples per
rollout, +28% with other seeds, -21% with 1e-4 changes of mass. This version measures
slippage over long walks with many simulations (see :func:`long_slippage`) and reruns
today's setting (1/480 s), the finer reference 1/960, 1/360, 1/300 and
1/300 + pyramidal cone + impratio 1, plus one diagnostic (today's timestep with the
contact as soft as MuJoCo makes it at 1/300). For every setting, on the same run:

* **speed** (simulated seconds per wall second, ONE thread) of (a) raw
  ``mj_step(m, d, nstep=substeps)`` per 60 Hz tick on one ``MjData`` walking the hand-made
  tripod, and (b) the project's batched loop (``run_episode`` recording everything +
  reward terms, i.e. one learning call) with 8 walk rollouts on 1 thread. Settings are
  interleaved in every round (shuffled order, seeded), the rounds are repeated, and each
  setting's figure is divided by today's setting *of the same round*; the median and the
  range of those ratios over the rounds are reported. CPU time of the process is recorded
  beside the wall time (the machine is shared: CPU time is less sensitive to that).
* **fidelity** (shipped weights, seeded, deterministic: a rerun gives the same numbers):

  1. walk distance in 6 s (the walk task's ``distance`` term), mean of 8 rollouts with
     0.02 rad initial joint noise, base pattern only, 0.30 Hz;
  2. raw tracking error, mean |applied command - joint position| over joints and time
     after 3 s, walking straight for 20 s at fixed 0.30 Hz and at fixed 1.3 Hz;
  3. slippage (tip faster than 0.025 m/s in contact) of long straight walks at 0.30 Hz
     (40 sims x 90 s) and 1.3 Hz (32 sims x 48 s), pooled over all legs and simulations
     and the paper's worst-leg figure (``metrics.slippage``); the first version's
     slippage figures are still computed and shown, not judged;
  4. climb: 10 rollouts of the climb task with the climbing module, the count on the
     plate at the end and the mean distance;
  5. DIL settled frequency: the DIL from 0.30 Hz walking straight, mean over the last
     20 s of the run, and the time it took to settle;

  and whether any simulation went unstable. Each figure's noise floor comes from today's
  setting with other seeds and with 1e-4 changes of mass and contact friction.

The rule (issue 9): adopt the cheapest setting (largest loop speed-up) whose fidelity
figures ALL stay within 5% of today's. The climb count is out of 10, where 5% is half a
rollout: a setting passes only with exactly today's count (``--climb-slack 1`` allows one
rollout either way; both verdicts are written).

Run::

    locoadapt physics-study runs/physics_study                 # ~12 min
    locoadapt physics-study runs/physics_study/quick --quick   # < 1 min

Writes ``results.json`` (every figure per setting, the rounds, the machine), ``results.md``
(the tables and the verdict) and ``speedup_vs_fidelity.png``.

Every use of locoadapt's internal API is in the ADAPTERS block right below.
"""

from __future__ import annotations

import json
import math
import os
import platform
import sys
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from locoadapt.assembly import assemble  # noqa: E402

# =====================================================================================
# ADAPTERS: the ONLY place that touches locoadapt's internal API.
# Everything below this block uses plain MuJoCo / numpy and these functions.
# =====================================================================================
from locoadapt.control.controller import ControllerConfig  # noqa: E402
from locoadapt.io import (  # noqa: E402
    deferred_interrupts,
    load_json,
    save_figure,
    write_text_atomic,
)
from locoadapt.learn.weights import load_shipped  # noqa: E402
from locoadapt.metrics import SLIP_SPEED_MPS as _SLIP_SPEED_MPS  # noqa: E402
from locoadapt.metrics import WORST as _WORST  # noqa: E402
from locoadapt.metrics import slippage as _slippage  # noqa: E402
from locoadapt.robots import get_robot  # noqa: E402

MORF = get_robot("morf")
"""The robot whose physics settings this study weighs (the paper's)."""
MORF_DIL = MORF.dil
from locoadapt.sim.simulation import (  # noqa: E402
    BatchSimulation,
    SimulationConfig,
    resolve_timing,
)
from locoadapt.sim.solver import CONES as _CONE  # noqa: E402
from locoadapt.sim.solver import SOLVERS as _SOLVER  # noqa: E402
from locoadapt.sim.solver import with_solver_options  # noqa: E402
from locoadapt.tasks import get_module, get_task, registered_modules  # noqa: E402
from locoadapt.tasks.climb import on_plate as _on_plate  # noqa: E402
from locoadapt.tasks.patterns import handmade_tripod_commands  # noqa: E402

API_TODAY_TIMESTEP_S: float = MORF.physics_timestep_s      # 1/480 s
API_CONTROL_RATE_HZ: float = MORF.control_rate_hz          # 60 Hz
API_RELEASE_TIME_S: float = MORF.release_time_s            # weld released at 1 s
API_INIT_NOISE_RAD = 0.02   # as locoadapt.experiments.evaluate.INIT_NOISE_RAD
API_BASE_BODY = "base"      # the robot's root body in every scene
API_FLOOR_GEOM = "floor"    # the ground plane added by the scene builder
API_FOOT_GEOMS = tuple(f"{leg}_foot" for leg in MORF.legs)  # the leg tips (contact friction:
# MuJoCo combines a pair's friction by the max, so both sides are scaled together)
API_SLIP_SPEED_MPS: float = _SLIP_SPEED_MPS  # a contacting tip faster than this slips
# what the fidelity runs record (the per-tick tracking error and power channels are
# recorded in any case); the speed bench records everything, as a learning call does
_FIDELITY_CHANNELS = ("body_pos", "roll", "pitch", "yaw", "desired_heading", "foot_speed",
                      "foot_contact", "frequency_hz")


def api_scene(task_name: str) -> mujoco.MjModel:
    """The compiled scene of a task ("walk" = flat ground, "climb" = plate ahead)."""
    return get_task(task_name).build_model()


def api_weights() -> Any:
    """The shipped weights (base + steer + climb)."""
    return load_shipped()


def api_make_sim(model: mujoco.MjModel, n_sims: int, timestep_s: float,
                 n_threads: int) -> Any:
    """A batch of ``n_sims`` simulations of ``model`` (its ``opt`` already set), stepped
    at ``timestep_s`` (the substeps per 60 Hz tick follow) on ``n_threads`` threads."""
    return BatchSimulation(model, n_sims, MORF,
                           SimulationConfig(physics_timestep_s=timestep_s, n_threads=n_threads))


def api_substeps(timestep_s: float) -> int:
    """Physics steps per control tick (raises if the timestep does not divide 1/60 s)."""
    return resolve_timing(MORF, SimulationConfig(physics_timestep_s=timestep_s)).substeps


def api_slippage(foot_speed: np.ndarray, contact: np.ndarray) -> np.ndarray:
    """The paper's slippage per rollout (n,): worst leg's fraction of slipping contact
    samples (``locoadapt.metrics.slippage``)."""
    return np.asarray(_slippage(foot_speed, contact), float)


def api_rollouts(sim: Any, task_name: str, weights: Any, seed: tuple[int, ...], *,
                 modules: tuple[str, ...] = (), frequency_hz: float | np.ndarray = 0.30,
                 dil: bool = False, duration_s: float | None = None,
                 metrics_start_s: float | None = None,
                 init_noise_rad: float = API_INIT_NOISE_RAD,
                 want_frequency: bool = False, record_all: bool = False,
                 want_feet: bool = False) -> dict[str, np.ndarray]:
    """One seeded rollout of ``task_name`` per simulation of ``sim``, as
    ``locoadapt.experiments.evaluate.rollouts`` wires them (shipped weights, the named
    modules on, the others zero). ``dil`` adapts the frequency with ``MORF_DIL`` from
    ``frequency_hz``; an array ``frequency_hz`` (n,) gives every simulation its own fixed
    CPG frequency (as ``calibrate_dil.straight_run`` does). Returns plain arrays (n,):
    distance, slippage, tracking_error (applied command vs joint position, metrics
    window), final_pos (n, 3), unstable,
    frequency_hz (n, T) when asked, and with ``want_feet`` foot_speed and foot_contact
    (n, T, L) of the metrics window. ``record_all`` records every quantity of the tick
    (as a learning call does; the speed bench), else only what the figures need."""
    task = get_task(task_name)
    if duration_s is not None:
        task = replace(task, duration_s=duration_s)
    start_s = task.robot.metrics_start_s if metrics_start_s is None else metrics_start_s
    start_tick = int(round(start_s * task.control_rate_hz))
    n = sim.n_sims
    order = registered_modules()
    enabled = [get_module(m) for m in modules]
    f = np.asarray(frequency_hz, float)
    if f.ndim and dil:
        raise ValueError("per-simulation frequencies need a fixed frequency (dil=False)")
    f0 = float(f.mean())
    cfg = ControllerConfig(frequency_hz=f0, adapt_frequency=dil,
                           dil=MORF_DIL) if dil else ControllerConfig(frequency_hz=f0)
    experiment = assemble(task, n, weights, cfg, enabled=enabled, modules=order, plant=sim,
                          frequencies_hz=np.broadcast_to(f, (n,)) if f.ndim else None)
    rng = np.random.default_rng(np.random.SeedSequence(list(seed)))
    ep = experiment.run(rng, init_noise_rad=init_noise_rad,
                        channels=None if record_all else _FIDELITY_CHANNELS)
    w = ep.recording.window(start_tick)
    terms = task.reward_terms(w, ep.episode)
    unstable = np.asarray(ep.unstable, bool)
    track = np.mean(w["tracking_error"], axis=1)
    for name in ("distance", "slippage"):
        terms[name] = np.where(unstable | ~np.isfinite(terms[name]), _WORST[name],
                               terms[name])
    out = {
        "distance": np.asarray(terms["distance"], float),
        "slippage": np.asarray(terms["slippage"], float),
        "tracking_error": np.where(unstable, np.inf, np.asarray(track, float)),
        "final_pos": np.asarray(w["body_pos"][:, -1], float),
        "unstable": unstable,
    }
    if want_frequency:
        out["frequency_hz"] = np.asarray(ep.recording["frequency_hz"], float)
    if want_feet:
        out["foot_speed"] = np.asarray(w["foot_speed"], float)
        out["foot_contact"] = np.asarray(w["foot_contact"], bool)
    return out


def api_on_plate(final_pos: np.ndarray) -> np.ndarray:
    """(n,) True where a climb rollout ended on the plate."""
    return np.asarray(_on_plate(final_pos), bool)


def api_raw_walk(model: mujoco.MjModel, n_ticks: int,
                 frequency_hz: float = 0.30) -> dict[str, float]:
    """Raw physics as ``benchmarks/bench_sim.py::_raw_physics``: one MjData of ``model``
    (``opt.timestep`` already set), held until 1 s, walking the hand-made tripod:
    ``mj_step(m, d, nstep=substeps)`` per tick on this thread. Returns wall and CPU
    seconds, the mean solver iterations of the last substep of each tick, min height and
    whether the state stayed finite."""
    d = mujoco.MjData(model)
    names = MORF.joint_names
    jq = np.array([model.jnt_qposadr[model.joint(n).id] for n in names])
    act = np.array([model.actuator(n).id for n in names])
    hold = model.equality("hold").id
    d.qpos[jq] = MORF.standing_pose_rad
    d.ctrl[act] = MORF.standing_pose_rad
    d.eq_active[hold] = 1
    mujoco.mj_forward(model, d)
    dt = 1.0 / API_CONTROL_RATE_HZ
    substeps = int(round(dt / model.opt.timestep))
    release = round(API_RELEASE_TIME_S / dt)
    cmds = [handmade_tripod_commands(MORF, k * dt, frequency_hz, 1)[0] for k in range(n_ticks)]
    niter = np.zeros(n_ticks)
    min_z = math.inf
    c0, t0 = time.process_time(), time.perf_counter()
    for k in range(n_ticks):
        if k == release:
            d.eq_active[hold] = 0
        d.ctrl[act] = cmds[k]
        mujoco.mj_step(model, d, nstep=substeps)
        niter[k] = d.solver_niter[0]
        min_z = min(min_z, d.qpos[2])
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    bad = sum(d.warning[int(w)].number for w in (mujoco.mjtWarning.mjWARN_BADQACC,
                                                 mujoco.mjtWarning.mjWARN_BADQVEL,
                                                 mujoco.mjtWarning.mjWARN_BADQPOS))
    return {"wall_s": wall, "cpu_s": cpu, "sim_s": n_ticks * dt,
            "solver_niter_mean": float(niter[min(release, n_ticks - 1):].mean()),
            "min_z_m": float(min_z),
            "stable": bool(np.isfinite(d.qpos).all() and bad == 0)}

# =====================================================================================
# end of ADAPTERS
# =====================================================================================


MIN_GAIN = 1.03
"""A setting counts as cheaper only with a median loop speed-up of at least 3% (and every
round faster than today's): smaller gains are within the timing noise of a shared machine."""



@dataclass(frozen=True)
class Setting:
    """One physics setting; ``None`` keeps today's (compiled) value."""

    name: str
    group: str                       # "today", "timestep", "iterations", ..., "combo"
    timestep_s: float = API_TODAY_TIMESTEP_S
    iterations: int | None = None
    ls_iterations: int | None = None
    tolerance: float | None = None
    cone: str | None = None          # "elliptic" | "pyramidal"
    impratio: float | None = None
    solver: str | None = None        # "newton" | "cg" | "pgs"
    contact_timeconst_s: float | None = None  # every geom's solref time constant
    perturb_rel: float = 0.0         # null ensemble: base mass and contact friction scaled
    perturb_seed: int = 0            # by (1 + perturb_rel * N(0, 1)), seeded

    def options(self) -> dict[str, Any]:
        """The fields that differ from today's (the timestep included when it does)."""
        d = {k: v for k, v in asdict(self).items() if k not in ("name", "group")
             and v is not None}
        if not d["perturb_rel"]:
            d.pop("perturb_rel")
            d.pop("perturb_seed")
        if abs(d["timestep_s"] - API_TODAY_TIMESTEP_S) < 1e-12:
            d.pop("timestep_s")
        return d

    def merged(self, other: Setting, name: str) -> Setting:
        """A combination: ``other``'s changed fields on top of this one's."""
        return replace(self, name=name, group="combo", **other.options())

    @property
    def substeps(self) -> int:
        return api_substeps(self.timestep_s)


def apply_setting(model: mujoco.MjModel, s: Setting) -> mujoco.MjModel:
    """A copy of the compiled ``model`` with the setting's options (and timestep)."""
    m = with_solver_options(model, cone=s.cone, solver=s.solver, impratio=s.impratio,
                            iterations=s.iterations, ls_iterations=s.ls_iterations,
                            tolerance=s.tolerance)
    m.opt.timestep = s.timestep_s
    if s.contact_timeconst_s is not None:
        m.geom_solref[:, 0] = s.contact_timeconst_s
    if s.perturb_rel:
        # the sliding friction of the floor AND the feet: a pair's friction is the max of
        # its two geoms' (both 1.0 here), so scaling the floor alone by a factor below 1
        # would change nothing (as in the first version of this study)
        z = np.random.default_rng(np.random.SeedSequence([s.perturb_seed, 41])).normal(size=2)
        m.body_mass[m.body(API_BASE_BODY).id] *= 1.0 + s.perturb_rel * z[0]
        ids = [m.geom(g).id for g in (API_FLOOR_GEOM,) + API_FOOT_GEOMS]
        m.geom_friction[ids, 0] *= 1.0 + s.perturb_rel * z[1]
    return m


def effective_contact_timeconst_s(model: mujoco.MjModel, timestep_s: float) -> float:
    """The contact time constant MuJoCo uses: the geoms' solref time constant, raised to
    2 x timestep (its default "refsafe" clamp) when shorter."""
    return max(float(model.geom_solref[:, 0].max()), 2.0 * timestep_s)


def today_options(model: mujoco.MjModel) -> dict[str, Any]:
    o = model.opt
    inv_cone = {v: k for k, v in _CONE.items()}
    inv_solver = {v: k for k, v in _SOLVER.items()}
    return {"timestep_s": API_TODAY_TIMESTEP_S, "substeps": api_substeps(API_TODAY_TIMESTEP_S),
            "integrator": int(o.integrator), "iterations": int(o.iterations),
            "ls_iterations": int(o.ls_iterations), "tolerance": float(o.tolerance),
            "cone": inv_cone[int(o.cone)], "impratio": float(o.impratio),
            "solver": inv_solver[int(o.solver)],
            "geom_solref_timeconst_s": sorted({float(x) for x in model.geom_solref[:, 0]})}


NULL_SETTING = "tol 1e-10 (null)"   # the first version's tighter-tolerance null (not rerun)


NULL_PERTURB_REL = 1e-4


def null_ensemble(quick: bool) -> list[Setting]:
    """Today's setting with physically negligible changes (base mass and contact friction
    scaled by 1 + 1e-4 N(0, 1): 0.3 g on the 2.76 kg base): they lose no fidelity, so what
    they move is how finely today's physics resolves each figure."""
    n = 1 if quick else 2
    return [Setting(f"null {NULL_PERTURB_REL:g} #{k}", "null", perturb_rel=NULL_PERTURB_REL,
                    perturb_seed=k) for k in range(n)]


SLOW_CONTACT_S = 2.0 / 300.0
"""The contact time constant at dt 1/300 (MuJoCo raises solref's 0.004 s to 2 x dt)."""


def study_settings(quick: bool) -> list[Setting]:
    """Today's setting, the finer reference 1/960, the cheaper timesteps and the cheapest
    combination of the first version, and a diagnostic: today's timestep with the contact
    as soft as MuJoCo makes it at 1/300 (group "diagnostic": not a candidate, not timed)."""
    today = Setting("today", "today")
    if quick:
        return [today, Setting("dt 1/300", "timestep", timestep_s=1 / 300)]
    return [today,
            Setting("dt 1/960", "timestep", timestep_s=1 / 960),
            Setting("dt 1/360", "timestep", timestep_s=1 / 360),
            Setting("dt 1/300", "timestep", timestep_s=1 / 300),
            Setting("dt 1/300 + pyramidal imp1", "combo", timestep_s=1 / 300,
                    cone="pyramidal", impratio=1.0),
            Setting("contact tc 2/300 s (dt 1/480)", "diagnostic",
                    contact_timeconst_s=SLOW_CONTACT_S)]


# ------------------------------------------------------------------------ study sizes
@dataclass(frozen=True)
class Sizes:
    walk_n: int = 8
    track_n: int = 4
    track_s: float = 20.0
    track_start_s: float = 3.0
    climb_n: int = 10
    dil_n: int = 3
    dil_s: float = 250.0
    dil_window_s: float = 20.0
    rounds: int = 5
    raw_s: float = 20.0         # simulated seconds of raw physics per speed sample
    loop_n: int = 8             # walk rollouts (6 s each) per loop speed sample
    fidelity_threads: int = 2
    seed: int = 0
    frequencies_hz: tuple[float, float] = (0.30, 1.3)
    check_settled: bool = True  # fail a setting whose DIL is still rising at the end
    # long straight walks for the slippage figures, per frequency of frequencies_hz:
    # simulations and episode length (s); the window starts at slip_start_s
    slip_n: tuple[int, int] = (40, 32)
    slip_s: tuple[float, float] = (90.0, 48.0)   # 1.3 Hz walks 0.26 m/s: 12 m of 20
    slip_start_s: float = 3.0
    slip_dither_rel: float = 0.005  # each simulation's frequency: f (1 + d), d in +-0.5%


QUICK = Sizes(walk_n=4, track_n=2, track_s=8.0, climb_n=4, dil_n=1, dil_s=30.0,
              dil_window_s=5.0, rounds=2, raw_s=5.0, loop_n=4, check_settled=False,
              slip_n=(8, 8), slip_s=(15.0, 10.0))


# ------------------------------------------------------------------------ fidelity
def settle_time_s(freq: np.ndarray, window_s: float, tol_rel: float = 0.02) -> float:
    """Time after which the 1 s running mean of the frequency (T,) stays within
    ``tol_rel`` of its mean over the last ``window_s`` (the settled value)."""
    r = API_CONTROL_RATE_HZ
    k = int(r)
    settled = freq[-int(window_s * r):].mean()
    smooth = np.convolve(freq, np.ones(k) / k, mode="valid")
    outside = np.flatnonzero(np.abs(smooth - settled) > tol_rel * settled)
    if outside.size == 0:
        return 0.0
    return float((outside[-1] + k) / r)


def fidelity(s: Setting, sz: Sizes, weights: Any, seed_set: int = 0) -> dict[str, Any]:
    """Every fidelity figure of setting ``s`` (deterministic for a given ``seed_set``)."""
    walk_model = apply_setting(api_scene("walk"), s)
    climb_model = apply_setting(api_scene("climb"), s)
    th = sz.fidelity_threads
    base_seed = sz.seed + 1000 * seed_set
    out: dict[str, Any] = {}
    unstable: dict[str, int] = {}
    t0 = time.perf_counter()

    sim = api_make_sim(walk_model, sz.walk_n, s.timestep_s, th)
    r = api_rollouts(sim, "walk", weights, (base_seed, 7))
    out["walk_distance_m"] = _stat(r["distance"])
    out["walk_slippage"] = _stat(r["slippage"])
    unstable["walk"] = int(r["unstable"].sum())

    sim = api_make_sim(walk_model, sz.track_n, s.timestep_s, th)
    for f in sz.frequencies_hz:
        r = api_rollouts(sim, "walk", weights, (base_seed, 13, int(round(f * 100))),
                         frequency_hz=f, duration_s=sz.track_s,
                         metrics_start_s=sz.track_start_s)
        tag = f"{f:.2f}".replace(".", "")
        out[f"tracking_error_{tag}_rad"] = _stat(r["tracking_error"])
        out[f"slippage_{tag}"] = _stat(r["slippage"])
        out[f"speed_{tag}_mps"] = _stat(r["distance"] / (sz.track_s - sz.track_start_s))
        unstable[f"track_{tag}"] = int(r["unstable"].sum())

    sim = api_make_sim(climb_model, sz.climb_n, s.timestep_s, th)
    r = api_rollouts(sim, "climb", weights, (base_seed, 7), modules=("climb",))
    plate = api_on_plate(r["final_pos"])
    out["climb_on_plate"] = {"count": int(plate.sum()), "n": int(plate.size),
                             "values": plate.astype(int).tolist()}
    out["climb_distance_m"] = _stat(r["distance"])
    unstable["climb"] = int(r["unstable"].sum())

    sim = api_make_sim(walk_model, sz.dil_n, s.timestep_s, th)
    r = api_rollouts(sim, "walk", weights, (base_seed, 17), dil=True, frequency_hz=0.30,
                     duration_s=sz.dil_s, want_frequency=True)
    fr = r["frequency_hz"]
    k = int(sz.dil_window_s * API_CONTROL_RATE_HZ)
    per = fr[:, -k:].mean(axis=1)
    out["dil_frequency_hz"] = _stat(per)
    out["dil_settle_time_s"] = _stat([settle_time_s(x, sz.dil_window_s) for x in fr])
    # 1 s means of the trace (for the settling figure / a later look), first sim
    sec = fr[0, : fr.shape[1] // 60 * 60].reshape(-1, 60).mean(axis=1)
    out["dil_trace_1s_hz"] = np.round(sec, 4).tolist()
    unstable["dil"] = int(r["unstable"].sum())

    slip = long_slippage(walk_model, s, sz, weights, base_seed)
    unstable.update(slip.pop("unstable"))
    out.update(slip)

    out["unstable"] = unstable
    out["any_unstable"] = bool(sum(unstable.values()) > 0)
    out["fidelity_wall_s"] = time.perf_counter() - t0
    return out


def long_slippage(walk_model: mujoco.MjModel, s: Setting, sz: Sizes, weights: Any,
                  base_seed: int) -> dict[str, Any]:
    """The slippage figures from long straight walks, per frequency f of
    ``sz.frequencies_hz``: ``sz.slip_n`` seeded simulations, each at its own fixed frequency
    f (1 + d) with d stratified over +-``sz.slip_dither_rel`` (seeded), for ``sz.slip_s``
    seconds; the window starts at ``sz.slip_start_s``.

    Why the dither: almost every slipping sample is the first or last sample of a stance
    (the tip still moving as the contact flag switches); whether it counts depends on
    where touchdown falls between two 60 Hz samples. At exactly 0.30 Hz (200 ticks per
    cycle) that sub-tick phase repeats every cycle, and the initial joint noise is pulled
    back by the servos during the hold, so all simulations of a batch walk the same
    trajectory and count the same samples: the figure is one draw, and 1e-4 changes of
    mass redraw it. A frequency 0.5% off drifts touchdown by up to one tick per cycle,
    so the simulations sample the sub-tick phase evenly; the mean of the symmetric dither
    is f, and slippage changes with frequency smoothly (0.011 at 0.30 Hz, 0.038 at 1.3
    Hz), so the dither's bias is second order.

    Figures: ``slip_pooled_<f>``: slipping / contact samples pooled over all legs and
    simulations (values: per simulation, for the SEM); ``slip_worst_<f>``: the paper's
    figure, the worst leg of each simulation (``metrics.slippage``), mean over them.
    ``slip_diag_<f>``: sample counts, the share of slipping samples at a contact edge,
    per-leg fractions, the mean tip speed in contact and the walking speed."""
    out: dict[str, Any] = {}
    unstable: dict[str, int] = {}
    for f, n, dur in zip(sz.frequencies_hz, sz.slip_n, sz.slip_s, strict=True):
        tag = f"{f:.2f}".replace(".", "")
        f100 = int(round(f * 100))
        u = np.random.default_rng(np.random.SeedSequence([base_seed, 31, f100])).uniform(size=n)
        d = (np.arange(n) + u) / n * 2.0 - 1.0
        freqs = f * (1.0 + sz.slip_dither_rel * d)
        sim = api_make_sim(walk_model, n, s.timestep_s, sz.fidelity_threads)
        r = api_rollouts(sim, "walk", weights, (base_seed, 29, f100), frequency_hz=freqs,
                         duration_s=dur, metrics_start_s=sz.slip_start_s, want_feet=True)
        c, v = r["foot_contact"], r["foot_speed"]
        slip = c & (v > API_SLIP_SPEED_MPS)
        nc, ns = c.sum(axis=1), slip.sum(axis=1)          # (n, L)
        per_sim = ns.sum(axis=1) / np.maximum(nc.sum(axis=1), 1)
        worst = api_slippage(v, c)
        edge = np.zeros_like(c)
        edge[:, 1:] |= c[:, 1:] != c[:, :-1]
        edge[:, :-1] |= c[:, :-1] != c[:, 1:]
        bad = r["unstable"]
        per_sim = np.where(bad, 1.0, per_sim)
        worst = np.where(bad, 1.0, worst)
        pooled = float(ns[~bad].sum() / max(nc[~bad].sum(), 1)) if (~bad).any() else 1.0
        out[f"slip_pooled_{tag}"] = {"mean": pooled, "std": float(per_sim.std()),
                                     "values": per_sim.tolist()}
        out[f"slip_worst_{tag}"] = _stat(worst)
        out[f"slip_diag_{tag}"] = {
            "n_sims": n, "duration_s": dur, "frequencies_hz": freqs.tolist(),
            "contact_samples": int(nc.sum()), "slipping_samples": int(ns.sum()),
            "edge_share": float((slip & edge).sum() / max(ns.sum(), 1)),
            "per_leg": (ns.sum(axis=0) / np.maximum(nc.sum(axis=0), 1)).tolist(),
            "contact_speed_mps": float(v[c].mean()) if c.any() else float("nan"),
            "speed_mps": float(np.mean(r["distance"]) / (dur - sz.slip_start_s)),
        }
        unstable[f"slip_{tag}"] = int(bad.sum())
    out["unstable"] = unstable
    return out


def _stat(v) -> dict[str, Any]:
    v = np.asarray(v, dtype=float)
    return {"mean": float(np.mean(v)), "std": float(np.std(v)), "values": v.tolist()}


# every figure, in table order (key, label); the 5% rule applies to those in JUDGED
FIGURES: list[tuple[str, str]] = [
    ("walk_distance_m", "walk d 6 s (m)"),
    ("tracking_error_030_rad", "track 0.30 (rad)"),
    ("tracking_error_130_rad", "track 1.3 (rad)"),
    ("slip_pooled_030", "slip 0.30 pooled"),
    ("slip_worst_030", "slip 0.30 worst leg"),
    ("slip_pooled_130", "slip 1.3 pooled"),
    ("slip_worst_130", "slip 1.3 worst leg"),
    ("climb_on_plate", "climb on plate"),
    ("climb_distance_m", "climb d (m)"),
    ("dil_frequency_hz", "DIL f (Hz)"),
    ("walk_slippage", "old: slip walk 6 s"),
    ("slippage_030", "old: slip 0.30 20 s"),
    ("slippage_130", "old: slip 1.3 20 s"),
]
OLD_SLIPPAGE_FIGURES = ("walk_slippage", "slippage_030", "slippage_130")
"""The first version's slippage figures (a few slipping samples each): shown, not judged."""
JUDGED = tuple(k for k, _ in FIGURES if k not in OLD_SLIPPAGE_FIGURES)


def figure_value(fid: dict[str, Any], key: str) -> float:
    v = fid[key]
    return float(v["count"]) if key == "climb_on_plate" else float(v["mean"])


def deviations(fid: dict[str, Any], ref: dict[str, Any]) -> dict[str, float]:
    """Relative deviation of each figure from the reference (today's)."""
    out = {}
    for key, _ in FIGURES:
        a, b = figure_value(fid, key), figure_value(ref, key)
        out[key] = (a - b) / abs(b) if b != 0 else (0.0 if a == b else math.inf)
    return out


SLIPPAGE_FIGURES = ("slip_pooled_030", "slip_worst_030", "slip_pooled_130", "slip_worst_130")


def noise_floor(ref: dict[str, Any], nulls: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """Per figure, how much it moves with no loss of fidelity: the largest of
    2 sqrt(2) SEM / |mean| of today's rollouts (2 sigma of the difference of two
    independent means) and |relative deviation from today| of every null setting (today
    with other seeds, with a tighter solver tolerance, with 1e-4 changes of mass and
    friction). The climb count has none (its rule is the count slack)."""
    out: dict[str, Any] = {"floor": {}, "sem_2sqrt2": {}, "nulls": {}}
    for key, _ in FIGURES:
        if key == "climb_on_plate":
            continue
        v = np.asarray(ref[key]["values"], float)
        sem = v.std(ddof=1) / math.sqrt(v.size) if v.size > 1 else 0.0
        a = 2 * math.sqrt(2) * sem / abs(v.mean()) if v.mean() else 0.0
        devs = {n: deviations(o, ref)[key] for n, o in nulls.items()}
        out["sem_2sqrt2"][key] = a
        out["nulls"][key] = devs
        out["floor"][key] = max([a] + [abs(x) for x in devs.values()])
    return out


def verdict(fid: dict[str, Any], ref: dict[str, Any], tol: float, climb_slack: int,
            dil_s: float, dil_window_s: float, check_settled: bool = True,
            noise: dict[str, float] | None = None, skip: tuple[str, ...] = ()
            ) -> dict[str, Any]:
    """Pass/fail of a setting against today's figures ``ref``. With ``noise``, a
    figure's tolerance is max(tol, its noise floor) (the noise-aware variant); figures in
    ``skip`` are not judged."""
    dev = deviations(fid, ref)
    judged = [k for k in JUDGED if k not in skip]
    tols = {k: max(tol, (noise or {}).get(k, 0.0)) for k in judged}
    fails = [k for k in judged if k != "climb_on_plate" and abs(dev[k]) > tols[k]]
    dcount = fid["climb_on_plate"]["count"] - ref["climb_on_plate"]["count"]
    if abs(dcount) > climb_slack:
        fails.append("climb_on_plate")
    if fid["any_unstable"]:
        fails.append("unstable")
    if check_settled and max(fid["dil_settle_time_s"]["values"]) > dil_s - dil_window_s:
        fails.append("dil_not_settled")
    worst = max(abs(dev[k]) for k in judged if k != "climb_on_plate")
    worst = max(worst, abs(dcount) / max(ref["climb_on_plate"]["count"], 1))
    return {"deviation": dev, "tolerance": tols, "climb_count_delta": int(dcount),
            "fails": fails, "passes": not fails, "worst_abs_deviation": float(worst)}


# ------------------------------------------------------------------------ speed
class SpeedBench:
    """Keeps one single-threaded loop simulation per setting; measures (a) and (b)."""

    def __init__(self, sz: Sizes, weights: Any):
        self.sz = sz
        self.weights = weights
        self.scene = api_scene("walk")
        self._sims: dict[str, tuple[mujoco.MjModel, Any]] = {}

    def _get(self, s: Setting):
        if s.name not in self._sims:
            m = apply_setting(self.scene, s)
            sim = api_make_sim(m, self.sz.loop_n, s.timestep_s, 1)
            api_rollouts(sim, "walk", self.weights, (99, 7), duration_s=1.5,  # warm-up
                         record_all=True)
            api_raw_walk(m, 30)
            self._sims[s.name] = (m, sim)
        return self._sims[s.name]

    def measure(self, s: Setting) -> dict[str, Any]:
        m, sim = self._get(s)
        r = api_raw_walk(m, int(self.sz.raw_s * API_CONTROL_RATE_HZ))
        out: dict[str, Any] = {
            "raw_sim_s_per_s": r["sim_s"] / r["wall_s"],
            "raw_sim_s_per_cpu_s": r["sim_s"] / max(r["cpu_s"], 1e-9),
            "raw_solver_niter": r["solver_niter_mean"], "raw_stable": r["stable"],
            "raw_min_z_m": r["min_z_m"]}
        c0, t0 = time.process_time(), time.perf_counter()
        res = api_rollouts(sim, "walk", self.weights, (self.sz.seed, 7), record_all=True)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        sim_s = self.sz.loop_n * 6.0
        out["loop_sim_s_per_s"] = sim_s / wall
        out["loop_sim_s_per_cpu_s"] = sim_s / max(cpu, 1e-9)
        out["loop_unstable"] = int(res["unstable"].sum())
        return out


SPEED_KEYS = ("raw_sim_s_per_s", "loop_sim_s_per_s", "raw_sim_s_per_cpu_s",
              "loop_sim_s_per_cpu_s")


def speed_rounds(bench: SpeedBench, settings: list[Setting], rounds: int, seed: int,
                 log) -> list[dict[str, Any]]:
    """``rounds`` interleaved rounds over all settings, each in its own seeded shuffled
    order. Today's setting is measured three times per round (first, middle, last); its
    figure in the round is the median of the three, so one slowed measurement of today
    (another process on the shared cores) does not skew every ratio of the round."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, 31]))
    others = [s for s in settings if s.name != "today"]
    today = next(s for s in settings if s.name == "today")
    out = []
    for i in range(rounds):
        order = [others[j] for j in rng.permutation(len(others))]
        mid = len(order) // 2
        seq = [today] + order[:mid] + [today] + order[mid:] + [today]
        t0 = time.perf_counter()
        figs: dict[str, Any] = {}
        samples = []
        for s in seq:
            f = bench.measure(s)
            if s.name == "today":
                samples.append(f)
            else:
                figs[s.name] = f
        figs["today"] = {**samples[0], **{k: float(np.median([x[k] for x in samples]))
                                          for k in SPEED_KEYS}}
        out.append({"order": [s.name for s in seq], "figures": figs,
                    "today_samples": samples, "wall_s": time.perf_counter() - t0})
        log(f"  speed round {i + 1}/{rounds}: {out[-1]['wall_s']:.1f} s")
    return out


def speed_summary(rounds: list[dict[str, Any]], names: list[str]) -> dict[str, Any]:
    out = {}
    for n in names:
        row: dict[str, Any] = {}
        for key in SPEED_KEYS:
            vals = np.array([r["figures"][n][key] for r in rounds])
            ratio = vals / np.array([r["figures"]["today"][key] for r in rounds])
            row[key] = {"median": float(np.median(vals)), "values": vals.tolist()}
            row[key.replace("sim_s_per", "ratio")] = {
                "median": float(np.median(ratio)), "min": float(ratio.min()),
                "max": float(ratio.max()), "values": ratio.tolist()}
        row["raw_solver_niter"] = float(np.median([r["figures"][n]["raw_solver_niter"]
                                                   for r in rounds]))
        row["raw_stable"] = bool(all(r["figures"][n]["raw_stable"] for r in rounds))
        row["loop_unstable"] = int(max(r["figures"][n]["loop_unstable"] for r in rounds))
        out[n] = row
    return out


# ------------------------------------------------------------------------ reporting
def _ratio_cell(sp: dict[str, Any] | None, key: str) -> str:
    if not sp:
        return "-"
    r = sp[key]
    return f"{r['median']:.2f} [{r['min']:.2f}-{r['max']:.2f}]"


def write_markdown(path: Path, res: dict[str, Any]) -> None:
    today = res["fidelity"]["today"]
    sz = res["sizes"]
    sp_today = res["speed"]["today"]
    tcs = res.get("contact_timeconst_s", {})
    lines = [
        "# Physics cost against fidelity (issue 9, item 0), second version",
        "",
        "Ported to the one-loop API; the slippage figures are measured from long straight "
        "walks (see below). The first version (24 settings, the slippage figures from 6-20 s "
        "runs) is in `results_v1.md` / `results_v1.json`.",
        "",
        f"Machine: {res['machine']['cpu_count']} cores ({res['machine']['platform']}), "
        f"MuJoCo {res['machine']['mujoco']}; load average {res['machine']['load_avg_start']}"
        f" at the start, {res['machine'].get('load_avg_end')} at the end (other work was "
        f"running). Study wall time {res['wall_s'] / 60:.1f} min.",
        "",
        f"Speed: {sz['rounds']} interleaved rounds (seeded shuffled order, today's setting "
        "measured first, in the middle and last of every round: the median of the three is "
        "the round's reference). Ratio to today's setting in the same round: median "
        "[min-max] over the rounds. (a) raw mj_step(nstep=substeps) per tick on one "
        f"MjData walking the hand-made tripod, {sz['raw_s']:.0f} s simulated; (b) the "
        f"batched loop (run_episode recording everything + reward terms, as one learning "
        f"call), {sz['loop_n']} walk rollouts of 6 s, 1 thread. Wall-clock ratios, and the "
        "(b) ratio from the process's CPU time (less sensitive to the other work on the "
        f"machine). Today's absolute speed: raw {sp_today['raw_sim_s_per_s']['median']:.1f}"
        f" sim-s/s ({sp_today['raw_sim_s_per_s']['median'] / today_dt(res):.0f} steps/s), "
        f"loop {sp_today['loop_sim_s_per_s']['median']:.1f} sim-s/s.",
        "",
        "Fidelity (value and % deviation from today's): walk d: distance term, 6 s, mean of "
        f"{sz['walk_n']} rollouts at 0.30 Hz; track: raw tracking error (applied command vs "
        f"joint position) after {sz['track_start_s']:.0f} s of {sz['track_s']:.0f} s at "
        f"fixed 0.30 / 1.3 Hz, mean of {sz['track_n']} sims; climb: {sz['climb_n']} "
        "rollouts with the climbing module, count on the plate and mean distance; DIL f: "
        f"from 0.30 Hz, mean of the last {sz['dil_window_s']:.0f} s of {sz['dil_s']:.0f} s, "
        f"{sz['dil_n']} sims. **Slippage** (tip faster than "
        f"{API_SLIP_SPEED_MPS} m/s while in contact): straight walks of "
        + " and ".join(f"{n} sims x {d:.0f} s at {f:.2f} Hz" for f, n, d in
                       zip(sz['frequencies_hz'], sz['slip_n'], sz['slip_s'], strict=True))
        + f", window from {sz['slip_start_s']:.0f} s, each simulation at its own fixed "
        f"frequency f (1 + d), d stratified over +-{100 * sz['slip_dither_rel']:.1f}% "
        "(seeded); *pooled*: slipping / contact samples over all legs and simulations; "
        "*worst leg*: the paper's figure (worst leg of each simulation), mean over the "
        "simulations. niter: mean Newton iterations of the raw run; contact tc: the contact "
        "time constant MuJoCo uses (solref 4 ms, raised to 2 x dt).",
        "",
        f"Today: `{res['today_options']}`",
        "",
    ]
    judged = [(k, lab) for k, lab in FIGURES if k in JUDGED]
    hdr = ["setting", "substeps", "contact tc (ms)", "niter", "(a) raw x", "(b) loop x",
           "(b) loop x CPU"] + [lab for _, lab in judged] + [
        "worst", "pass (5%)", "pass (noise-aware)", "pass (slippage not judged)"]
    lines.append("| " + " | ".join(hdr) + " |")
    lines.append("|" + "---|" * len(hdr))

    def fig_cell(name: str, key: str) -> str:
        fid, v = res["fidelity"][name], res["verdicts"][name]
        if key == "climb_on_plate":
            c = fid[key]
            return f"{c['count']}/{c['n']} ({v['climb_count_delta']:+d})"
        val = fid[key]["mean"]
        if name == "today":
            return f"{val:.4g}"
        return f"{val:.4g} ({100 * v['deviation'][key]:+.1f}%)"

    for name in res["order"]:
        sp = res["speed"].get(name)
        fid = res["fidelity"][name]
        v = res["verdicts"][name]
        s = res["settings"][name]
        unstable = fid["any_unstable"]
        tc = tcs.get(name)
        cells = [name + (" (diagnostic)" if s["group"] == "diagnostic" else ""),
                 str(s["substeps"]), f"{1000 * tc:.2f}" if tc else "-",
                 f"{sp['raw_solver_niter']:.1f}" if sp else "-"]
        for key in ("raw_ratio_s", "loop_ratio_s", "loop_ratio_cpu_s"):
            c = _ratio_cell(sp, key)
            cells.append(c + (" (unstable)" if unstable and sp else ""))
        cells += [fig_cell(name, k) for k, _ in judged]
        cells.append(f"{100 * v['worst_abs_deviation']:.1f}%")
        for vv in (v, res["verdicts_noise_aware"][name], res["verdicts_no_slippage"][name]):
            cells.append("yes" if vv["passes"] else "no: " + ", ".join(vv["fails"]))
        lines.append("| " + " | ".join(cells) + " |")

    nf = res["noise_floor"]
    nulls = list(next(iter(nf["nulls"].values())).keys()) if nf["nulls"] else []
    lines += ["", "## How finely today's physics resolves each figure (noise floor)", "",
              "Settings that lose no fidelity: today's with a second, independent set of "
              "seeds (seeds B: other initial joint noise and other frequency dithers); with "
              "the base mass and the contact friction (floor and feet) scaled by "
              f"1 + {NULL_PERTURB_REL:g} N(0,1). Their deviation from today is what a "
              "figure moves for no physical reason. The noise floor is the largest of those "
              "and of 2 sqrt(2) SEM/mean (2 sigma of the difference of two independent "
              "means, from the spread over today's simulations).", "",
              "| figure | today | std/mean per sim | 2 sqrt(2) SEM/mean | " +
              " | ".join(nulls) + " | noise floor |",
              "|" + "---|" * (5 + len(nulls))]
    for key, lab in FIGURES:
        if key == "climb_on_plate":
            counts = [res["fidelity"][n][key]["count"] for n in nulls]
            lines.append(f"| {lab} | {today[key]['count']}/{today[key]['n']} | - | - | " +
                         " | ".join(f"{c}/{today[key]['n']}" for c in counts) + " | - |")
            continue
        a = today[key]["mean"]
        rel = today[key]["std"] / abs(a) if a else float("nan")
        lines.append(f"| {lab} | {a:.4g} | {100 * rel:.1f}% | "
                     f"{100 * nf['sem_2sqrt2'][key]:.1f}% | " +
                     " | ".join(f"{100 * nf['nulls'][key][n]:+.1f}%" for n in nulls) +
                     f" | {100 * nf['floor'][key]:.1f}% |")

    lines += ["", "## Slippage samples", "",
              "Per setting and frequency: slipping / contact samples (all legs and sims), the "
              "share of slipping samples that are the first or last sample of a stance, the "
              "pooled fraction per leg (lf lm lh rf rm rh), the mean tip speed in contact "
              "and the walking speed.", "",
              "| setting | f (Hz) | slipping / contact samples | at a contact edge | "
              "per leg | tip speed in contact (mm/s) | walking speed (m/s) |",
              "|---|---|---|---|---|---|---|"]
    for name in res["order"]:
        fid = res["fidelity"][name]
        for f in sz["frequencies_hz"]:
            tag = f"{f:.2f}".replace(".", "")
            dg = fid[f"slip_diag_{tag}"]
            lines.append(f"| {name} | {f:.2f} | {dg['slipping_samples']} / "
                         f"{dg['contact_samples']} | {100 * dg['edge_share']:.0f}% | "
                         + " ".join(f"{x:.4f}" for x in dg["per_leg"]) +
                         f" | {1000 * dg['contact_speed_mps']:.2f} | {dg['speed_mps']:.4f} |")

    old = [(k, lab) for k, lab in FIGURES if k in OLD_SLIPPAGE_FIGURES]
    lines += ["", "## The first version's slippage figures (not judged)", "",
              "6 s walk rollouts (8) and 20 s runs (4 sims) at exactly 0.30 / 1.3 Hz: a few "
              "slipping samples per rollout.", "",
              "| setting | " + " | ".join(lab for _, lab in old) + " |",
              "|" + "---|" * (1 + len(old))]
    for name in res["order"]:
        lines.append(f"| {name} | " + " | ".join(fig_cell(name, k) for k, _ in old) + " |")

    st = today["dil_settle_time_s"]
    lines += ["", f"DIL settling (today): the 1 s running mean of the frequency stays within "
              f"2% of its final value after {st['mean']:.0f} s (per sim: "
              f"{', '.join(f'{x:.0f}' for x in st['values'])} s) of the {sz['dil_s']:.0f} s "
              "run.", ""]
    rec = res["recommendation"]
    lines += ["## Verdict", "",
              f"Rule: all judged figures within {100 * res['tolerance']:.0f}% of today's, the "
              f"climb count within {res['climb_slack']} of today's (out of 10: 5% is half a "
              "rollout), no unstable simulation, the DIL settled before the last "
              f"{sz['dil_window_s']:.0f} s"
              f"{'' if sz['check_settled'] else ' (not checked with --quick)'}; "
              "cheapest = largest median (b) loop speed-up (wall clock), counted only when "
              f"at least {MIN_GAIN:.2f}x and faster than today in every round by CPU time.",
              "",
              f"**Recommended (the issue's rule): {rec['name']}** (`{rec['options']}`): "
              f"loop speed-up {rec['loop_ratio']:.2f}x, raw physics {rec['raw_ratio']:.2f}x, "
              f"worst fidelity deviation {100 * rec['worst_abs_deviation']:.1f}%.", ""]
    for key, label in (("recommendation_slack1", "With one climb rollout of slack"),
                       ("recommendation_noise_aware",
                        "Noise-aware (each figure's tolerance = max(5%, its noise floor))"),
                       ("recommendation_no_slippage",
                        "Slippage figures not judged (the others at 5%)")):
        if key in res:
            r = res[key]
            lines.append(f"- {label}: **{r['name']}** (`{r['options']}`), loop "
                         f"{r['loop_ratio']:.2f}x [{r['loop_ratio_range'][0]:.2f}-"
                         f"{r['loop_ratio_range'][1]:.2f}] wall, "
                         f"{r['loop_ratio_cpu']:.2f}x CPU; raw {r['raw_ratio']:.2f}x.")
    lines += ["", f"Reproduce: `{res['command']}`"]
    write_text_atomic(path, "\n".join(lines) + "\n")


def today_dt(res: dict[str, Any]) -> float:
    return res["today_options"]["timestep_s"]


def write_plot(path: Path, res: dict[str, Any]) -> None:
    """Speed-up of the loop (median of the rounds, bars: CPU-time range) against the worst
    fidelity deviation, one point per setting; left all figures, right without the
    slippage figures. Unstable settings are left out."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(14, 6.5), sharey=True)
    panels = (("verdicts", "all figures"),
              ("verdicts_no_slippage", "slippage figures left out"))
    for ax, (vkey, title) in zip(axes, panels, strict=True):
        same_as_today = []
        for name in res["order"]:
            sp = res["speed"].get(name)
            if sp is None or res["fidelity"][name]["any_unstable"]:
                continue
            v = res[vkey][name]
            x = 100 * v["worst_abs_deviation"]
            y = sp["loop_ratio_s"]["median"]
            lo, hi = sp["loop_ratio_cpu_s"]["min"], sp["loop_ratio_cpu_s"]["max"]
            if name == "today":
                color, marker, ms = "k", "*", 18
            else:
                color = "tab:green" if v["passes"] else "tab:red"
                marker = "s" if res["settings"][name]["group"] == "combo" else "o"
                ms = 7
            ax.errorbar([max(x, 0.01)], [y], yerr=[[max(y - lo, 0)], [max(hi - y, 0)]],
                        fmt=marker, color=color, ms=ms, capsize=2)
            if x < 1e-6 and name != "today":
                same_as_today.append(name)
            elif name != "today":
                ax.annotate(name, (max(x, 0.01), y), fontsize=7, xytext=(4, 3),
                            textcoords="offset points")
        ax.annotate("today" + (" = " + ", ".join(same_as_today) if same_as_today else ""),
                    (0.01, 1.0), fontsize=7, xytext=(6, -14), textcoords="offset points")
        ax.axvline(100 * res["tolerance"], color="0.5", ls="--", lw=1)
        ax.axhline(1.0, color="0.7", lw=0.8)
        ax.set_xscale("log")
        ax.set_xlabel("worst |deviation| from today's setting (%; 0 drawn at 0.01)")
        ax.set_title(f"{title}: green = within {100 * res['tolerance']:.0f}% (climb count "
                     f"within {res['climb_slack']}), red = not", fontsize=9)
        ax.grid(alpha=0.3, which="both")
    axes[0].set_ylabel("speed-up of the batched loop vs today\n(wall-clock median of the "
                       "rounds; bars: CPU-time range)")
    fig.suptitle("MORF physics settings: speed-up vs fidelity (* today, squares: "
                 "combinations, unstable settings left out)", fontsize=10)
    fig.tight_layout()
    save_figure(fig, path, dpi=120)
    plt.close(fig)


# ------------------------------------------------------------------------ main
def run_study(out_dir: Path, quick: bool = False, tolerance: float = 0.05,
              climb_slack: int = 0) -> dict[str, Any]:
    t_start = time.perf_counter()
    load_start = [round(x, 2) for x in os.getloadavg()]
    out_dir.mkdir(parents=True, exist_ok=True)
    sz = QUICK if quick else Sizes()
    log_lines: list[str] = []     # log.txt is written with the results (complete or absent)

    def log(msg: str) -> None:
        line = f"[{time.perf_counter() - t_start:7.1f} s] {msg}"
        print(line, flush=True)
        log_lines.append(line + "\n")

    weights = api_weights()
    study = study_settings(quick)
    nulls = [Setting("today (seeds B)", "null")] + null_ensemble(quick)
    settings: dict[str, Setting] = {s.name: s for s in study + nulls}
    fid: dict[str, dict[str, Any]] = {}
    log(f"{len(study)} settings, {len(nulls)} null settings; sizes {sz}")

    def one(s: Setting, seed_set: int = 0) -> None:
        fid[s.name] = fidelity(s, sz, weights, seed_set=seed_set)
        f = fid[s.name]
        log(f"{s.name}: {f['fidelity_wall_s']:.1f} s; slip pooled 0.30 "
            f"{f['slip_pooled_030']['mean']:.5f} worst {f['slip_worst_030']['mean']:.5f}, "
            f"1.3 {f['slip_pooled_130']['mean']:.5f} worst {f['slip_worst_130']['mean']:.5f}"
            f"; unstable {sum(f['unstable'].values())}")

    one(study[0])
    log(f"  today's DIL settles after {fid['today']['dil_settle_time_s']['values']} s at "
        f"{fid['today']['dil_frequency_hz']['mean']:.3f} Hz")
    for s in nulls:
        one(s, seed_set=1 if s.name == "today (seeds B)" else 0)
    for s in study[1:]:
        one(s)

    null_names = [s.name for s in nulls]
    res_noise = noise_floor(fid["today"], {n: fid[n] for n in null_names})

    bench = SpeedBench(sz, weights)
    timed = [s for s in study if s.group != "diagnostic"]
    rounds = speed_rounds(bench, timed, sz.rounds, sz.seed, log)
    speed = speed_summary(rounds, [s.name for s in timed])
    for n in speed:
        if not speed[n]["raw_stable"] or speed[n]["loop_unstable"]:
            fid[n]["any_unstable"] = True
            fid[n]["unstable"]["speed_runs"] = 1

    order = ["today"] + [s.name for s in nulls] + [s.name for s in study[1:]]
    cmd = "python -m locoadapt.experiments.physics_study " + str(out_dir) + \
        (" --quick" if quick else "")
    res: dict[str, Any] = {
        "command": cmd,
        "machine": {"cpu_count": os.cpu_count(), "platform": platform.platform(),
                    "python": sys.version.split()[0], "mujoco": mujoco.__version__,
                    "load_avg_start": load_start},
        "quick": quick, "tolerance": tolerance, "climb_slack": climb_slack,
        "min_gain": MIN_GAIN,
        "sizes": asdict(sz),
        "today_options": today_options(api_scene("walk")),
        "settings": {n: {**asdict(s), "options": s.options(), "substeps": s.substeps}
                     for n, s in settings.items()},
        "order": order,
        "fidelity": fid,
        "noise_floor": res_noise,
        "contact_timeconst_s": {
            n: effective_contact_timeconst_s(apply_setting(api_scene("walk"), s), s.timestep_s)
            for n, s in settings.items()},
        "speed": speed,
        "rounds": rounds,
        "first_version": "results_v1.json (24 settings, 6-20 s slippage figures)",
    }
    res["machine"]["load_avg_end"] = [round(x, 2) for x in os.getloadavg()]
    res["wall_s"] = time.perf_counter() - t_start
    write_outputs(out_dir, res)
    log(f"recommended: {res['recommendation']['name']} "
        f"(loop x{res['recommendation']['loop_ratio']:.2f}); noise-aware: "
        f"{res['recommendation_noise_aware']['name']}; slippage not judged: "
        f"{res['recommendation_no_slippage']['name']}; wall {res['wall_s']:.0f} s")
    write_text_atomic(out_dir / "log.txt", "".join(log_lines))
    return res


def finalize(res: dict[str, Any]) -> dict[str, Any]:
    """Verdicts and recommendations from the measured figures in ``res`` (also used by
    ``--report-only``, which rewrites the reports of a finished study without rerunning)."""
    fid, speed, sz = res["fidelity"], res["speed"], res["sizes"]
    tol, slack0 = res["tolerance"], res["climb_slack"]
    floor = res["noise_floor"]["floor"]

    def judge(name: str, slack: int = slack0, mode: str = "strict") -> dict[str, Any]:
        return verdict(fid[name], fid["today"], tol, slack, sz["dil_s"], sz["dil_window_s"],
                       sz["check_settled"], noise=floor if mode == "noise" else None,
                       skip=SLIPPAGE_FIGURES if mode == "no_slippage" else ())

    res["verdicts"] = {n: judge(n) for n in fid}
    res["verdicts_climb_slack1"] = {n: judge(n, 1) for n in fid}
    res["verdicts_noise_aware"] = {n: judge(n, mode="noise") for n in fid}
    res["verdicts_no_slippage"] = {n: judge(n, mode="no_slippage") for n in fid}

    def recommend(slack: int, mode: str = "strict") -> dict[str, Any]:
        ok = [n for n in speed if judge(n, slack, mode)["passes"]]
        # cheaper only when clearly so: median wall-clock speed-up >= MIN_GAIN and faster
        # than today in every round by CPU time (the wall clock of a single round can be
        # slowed by the other work on the shared cores)
        cheaper = [n for n in ok if n == "today" or (
            speed[n]["loop_ratio_s"]["median"] >= MIN_GAIN
            and speed[n]["loop_ratio_cpu_s"]["min"] > 1.0)]
        best = max(cheaper, key=lambda n: speed[n]["loop_ratio_s"]["median"])
        sp = speed[best]
        return {"name": best, "options": res["settings"][best]["options"],
                "substeps": res["settings"][best]["substeps"],
                "loop_ratio": sp["loop_ratio_s"]["median"],
                "loop_ratio_range": [sp["loop_ratio_s"]["min"], sp["loop_ratio_s"]["max"]],
                "loop_ratio_cpu": sp["loop_ratio_cpu_s"]["median"],
                "loop_ratio_cpu_range": [sp["loop_ratio_cpu_s"]["min"],
                                         sp["loop_ratio_cpu_s"]["max"]],
                "raw_ratio": sp["raw_ratio_s"]["median"],
                "raw_ratio_cpu": sp["raw_ratio_cpu_s"]["median"],
                "worst_abs_deviation": judge(best, slack, mode)["worst_abs_deviation"],
                "passing": sorted(ok, key=lambda n: -speed[n]["loop_ratio_s"]["median"])}

    res["recommendation"] = recommend(slack0)
    if slack0 == 0:
        res["recommendation_slack1"] = recommend(1)
    res["recommendation_noise_aware"] = recommend(slack0, "noise")
    res["recommendation_no_slippage"] = recommend(slack0, "no_slippage")
    return res


def write_outputs(out_dir: Path, res: dict[str, Any]) -> None:
    """results.json, results.md and the plot, each atomically; Ctrl-C, SIGTERM and SIGHUP
    wait until all three are written."""
    finalize(res)
    with deferred_interrupts():
        write_text_atomic(out_dir / "results.json", json.dumps(res, indent=1, default=_json))
        write_markdown(out_dir / "results.md", res)
        write_plot(out_dir / "speedup_vs_fidelity.png", res)


def _json(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(type(o))


def report_only(out_dir: Path, tolerance: float = 0.05, climb_slack: int = 0) -> None:
    """Rewrite results.md, the plot and the verdicts of ``out_dir/results.json`` with another
    ``tolerance`` / ``climb_slack``, without simulating."""
    res = load_json(out_dir / "results.json", "physics-study results")
    res["tolerance"], res["climb_slack"] = tolerance, climb_slack
    write_outputs(out_dir, res)
    print((out_dir / "results.md").read_text())
