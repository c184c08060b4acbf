"""The ``ray`` back end (extra ``locoadapt[ray]``): long-lived actors on every node.

Each node of the Ray runtime gets ``actors_per_node`` (default 0: one per CPU, as the
local back end runs one worker process per core) :class:`~locoadapt.parallel.worker.Worker`
actors that reserve the node's CPUs between them and own batch
simulations on those cores (so nothing else Ray schedules competes with them). Sweep jobs
(a configuration and its seeds; metrics back, never time series) go to the actors with at
most ``slots + 1`` in flight per actor: ``slots`` running (default one, batched on all the
actor's cores) and one queued so that no core waits for a round trip. More slots run
configurations side by side in threads of the actor, which measured slower here (the
Python part of their tick loops takes turns on the GIL); ``actors_per_node`` > 1 runs
them side by side in processes. Learning gets a
:class:`RayRolloutEngine`: each PI^BB iteration's batch of rollouts is split in one
contiguous chunk per actor (sized by its cores); each chunk draws exactly the numbers it
gets in the whole batch (:mod:`locoadapt.parallel.rng`), so the rewards, and so the
learned weights, are bit-identical to the local engine's.

Faults: actors restart (``max_restarts``) when their process dies; a job or chunk whose
actor died is started again, on any live actor, up to :data:`~locoadapt.parallel.
MAX_ATTEMPTS` times; an actor that cannot come back is dropped.

``address``: ``auto`` connects to the runtime already running on this machine (``ray
start --head``, or ``RAY_ADDRESS``) or starts a local one; anything else is a cluster
address (``HOST:6379``; ``ray://HOST:10001`` needs Ray Client, ``ray[client]``); a
runtime this process has already initialised is used as it is. A runtime this back end
started is shut down by :meth:`RayBackend.close`; one it connected to is left running.
"""

from __future__ import annotations

import contextlib
import logging
import os
import sys
import uuid
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from typing import Any

import numpy as np

from locoadapt.errors import UserError, install_hint
from locoadapt.learn.rollout import MujocoBatchEngine, RolloutResult
from locoadapt.parallel.base import MAX_ATTEMPTS, Outcome
from locoadapt.parallel.worker import ChunkResult, EngineSpec, Worker

ACTOR_MAX_RESTARTS = 8
"""How often Ray restarts a worker actor whose process died."""
PLACEMENT_TIMEOUT_S = 120.0
"""How long the actors may take to start (CPUs taken by another job make them wait)."""


def import_ray() -> Any:
    """The ``ray`` module, or one clear UserError line when the extra is not installed."""
    try:
        import ray
    except ImportError:
        raise UserError("--ray: Ray is not installed; install the extra with "
                        f"{install_hint('ray')}") from None
    return ray


CONNECT_TIMEOUT_S = 5.0
"""How long a cluster address may take to accept a TCP connection (Ray itself retries a
wrong address for minutes)."""


def _check_reachable(address: str) -> None:
    """One UserError line when nothing listens at a ``HOST:PORT`` address."""
    import socket

    if address == "auto" or "://" in address:
        return
    host, sep, port = address.rpartition(":")
    if not sep or not port.isdigit():
        raise UserError(f"--ray {address}: expected auto or HOST:PORT (e.g. HEAD:6379)")
    try:
        conn = socket.create_connection((host.strip("[]") or "127.0.0.1", int(port)),
                                        timeout=CONNECT_TIMEOUT_S)
    except OSError as err:
        raise UserError(f"--ray {address}: no Ray head answers there ({err.strerror or err}); "
                        f"start one with ray start --head") from None
    try:
        # a Ray head's GCS is a gRPC server: HTTP/2, which answers a client's connection
        # preface with its SETTINGS frame at once; anything else there (another service,
        # a port that accepts and says nothing) would keep ray.init retrying for minutes
        conn.settimeout(CONNECT_TIMEOUT_S)
        conn.sendall(_HTTP2_PREFACE + _HTTP2_EMPTY_SETTINGS)
        head = b""
        while len(head) < 9:
            chunk = conn.recv(9 - len(head))
            if not chunk:
                break
            head += chunk
    except OSError:
        head = b""
    finally:
        conn.close()
    if len(head) < 9 or head[3] != _HTTP2_SETTINGS:
        raise UserError(f"--ray {address}: something answers there, but not a Ray head (no "
                        f"gRPC reply within {CONNECT_TIMEOUT_S:g} s); the head's address is "
                        "the one ray start --head prints")


_HTTP2_PREFACE = b"PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n"
_HTTP2_EMPTY_SETTINGS = b"\x00\x00\x00\x04\x00\x00\x00\x00\x00"
_HTTP2_SETTINGS = 0x04


@contextlib.contextmanager
def _quiet_stderr():
    """Ray's own logging (Python and its C++ core, which writes to file descriptor 2) is
    silenced while it connects: a failure is the project's one line, not 20 of Ray's."""
    for name in ("ray", "ray._private", "ray.worker"):
        logging.getLogger(name).setLevel(logging.CRITICAL)
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


def _one_line(err: BaseException) -> str:
    text = str(err).strip().splitlines()
    return f"{type(err).__name__}: {text[-1] if text else ''}"[:300]


class RayBackend:
    """Worker actors on every node of a Ray runtime (see the module docstring)."""

    name = "ray"

    def __init__(self, address: str = "auto", actors_per_node: int = 0,
                 slots_per_actor: int = 1, max_attempts: int = MAX_ATTEMPTS):
        """``actors_per_node``: actors on each node (0: one per CPU); ``slots_per_actor``:
        jobs an actor runs at once (0: one per core)."""
        ray = import_ray()
        from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

        if actors_per_node < 0 or slots_per_actor < 0:
            raise ValueError("actors_per_node and slots_per_actor must be >= 0")
        self.ray = ray
        self.max_attempts = max_attempts
        self.started_runtime = False
        if not ray.is_initialized():
            _check_reachable(address)
            try:
                with _quiet_stderr():
                    ray.init(address=None if address == "auto" else address,
                             logging_level=logging.ERROR, log_to_driver=False)
            except (ConnectionError, ValueError, RuntimeError) as err:
                raise UserError(f"--ray {address}: cannot connect ({_one_line(err)}); a "
                                f"cluster with token authentication also needs "
                                f"RAY_AUTH_MODE=token and its token") from None
            self.started_runtime = True
        remote = ray.remote(Worker)
        self.actors: list[Any] = []
        self.threads: list[int] = []
        for node in ray.nodes():
            cpus = int(node.get("Resources", {}).get("CPU", 0))
            if not node.get("Alive") or cpus < 1:
                continue
            n_actors = min(actors_per_node or cpus, cpus)
            per = max(1, cpus // n_actors)
            for _ in range(n_actors):
                slots = slots_per_actor or per
                self.actors.append(remote.options(
                    num_cpus=per, max_restarts=ACTOR_MAX_RESTARTS, max_task_retries=0,
                    max_concurrency=max(1, slots),
                    scheduling_strategy=NodeAffinitySchedulingStrategy(node["NodeID"],
                                                                       soft=False),
                ).remote(threads=per, slots=slots))
                self.threads.append(per)
        if not self.actors:
            self.close()
            raise UserError(f"--ray {address}: the Ray runtime has no node with a CPU")
        try:
            self.info = ray.get([a.info.remote() for a in self.actors],
                                timeout=PLACEMENT_TIMEOUT_S)
        except ray.exceptions.GetTimeoutError:
            self.close()
            raise UserError(f"--ray {address}: the worker actors did not start within "
                            f"{PLACEMENT_TIMEOUT_S:.0f} s (are the CPUs taken by another "
                            f"job?)") from None
        self.alive = [True] * len(self.actors)

    @property
    def slots(self) -> int:
        return sum(i["slots"] for i, ok in zip(self.info, self.alive, strict=True) if ok)

    # ------------------------------------------------------------------ faults
    def recover(self, a: int) -> None:
        """After a task of actor ``a`` failed because its process died: wait until Ray has
        restarted it, or drop it when it cannot come back."""
        ray = self.ray
        try:
            ray.get(self.actors[a].ping.remote(), timeout=PLACEMENT_TIMEOUT_S)
        except (ray.exceptions.RayActorError, ray.exceptions.GetTimeoutError):
            self.alive[a] = False
        if not any(self.alive):
            raise RuntimeError("every Ray worker actor died and could not be restarted")

    def _next_actor(self, load: list[int], cap: list[int]) -> int | None:
        free = [a for a in range(len(self.actors)) if self.alive[a] and load[a] < cap[a]]
        return min(free, key=lambda a: load[a] / cap[a]) if free else None

    # ------------------------------------------------------------------ jobs
    def map_unordered(self, fn: Callable[[Any, int], Any], jobs: Sequence[Any]
                      ) -> Iterator[Outcome]:
        ray = self.ray
        todo = deque(range(len(jobs)))
        attempts = [0] * len(jobs)
        cap = [i["slots"] + 1 for i in self.info]
        load = [0] * len(self.actors)
        inflight: dict[Any, tuple[int, int]] = {}
        try:
            while todo or inflight:
                while todo:
                    a = self._next_actor(load, cap)
                    if a is None:
                        break
                    i = todo.popleft()
                    attempts[i] += 1
                    inflight[self.actors[a].run.remote(fn, jobs[i])] = (i, a)
                    load[a] += 1
                ready, _ = ray.wait(list(inflight), num_returns=1)
                for ref in ready:
                    i, a = inflight.pop(ref)
                    load[a] -= 1
                    try:
                        value, wall, name = ray.get(ref)
                    except ray.exceptions.RayActorError as err:
                        self.recover(a)
                        if attempts[i] >= self.max_attempts:
                            yield Outcome(i, error=f"Ray worker died {attempts[i]} times "
                                          f"({_one_line(err)})", attempts=attempts[i])
                        else:
                            todo.appendleft(i)
                        continue
                    except ray.exceptions.RayTaskError as err:
                        yield Outcome(i, error=_one_line(err.cause or err),
                                      attempts=attempts[i])
                        continue
                    yield Outcome(i, value, attempts=attempts[i], wall_s=wall, worker=name)
        finally:
            for ref in inflight:                # stopped early (Ctrl-C): drop the rest
                try:
                    ray.cancel(ref)
                except Exception:  # noqa: BLE001 - the task may be gone already
                    pass

    def rollout_engine(self, engine: MujocoBatchEngine) -> RayRolloutEngine:
        """A :class:`RayRolloutEngine` mirroring ``engine`` (kept as ``last_engine``, whose
        ``last_chunks`` say where the last call's rollouts ran)."""
        self.last_engine = RayRolloutEngine(engine, self)
        return self.last_engine

    def ping_round_trip_s(self, n: int = 200) -> float:
        """Mean time of a synchronous no-op call to the first actor (s)."""
        import time

        ray = self.ray
        ray.get(self.actors[0].ping.remote())
        t0 = time.perf_counter()
        for _ in range(n):
            ray.get(self.actors[0].ping.remote())
        return (time.perf_counter() - t0) / n

    def close(self) -> None:
        ray = self.ray
        for actor in getattr(self, "actors", []):
            try:
                ray.kill(actor)
            except Exception:  # noqa: BLE001 - an actor already gone is what we want
                pass
        self.actors = []
        if self.started_runtime and ray.is_initialized():
            ray.shutdown()
        self.started_runtime = False


class RayRolloutEngine:
    """A :class:`~locoadapt.learn.rollout.RolloutEngine` that splits every call's rollouts
    over the :class:`RayBackend`'s actors and returns exactly what ``local`` (the
    :class:`MujocoBatchEngine` it mirrors) returns, without the time series
    (``RolloutResult.episode`` is None)."""

    def __init__(self, local: MujocoBatchEngine, backend: RayBackend):
        self.local, self.backend = local, backend
        self.task, self.frozen = local.task, local.frozen
        self.controller, self.sim = local.controller, local.sim
        self.spec = EngineSpec.of(local, token=uuid.uuid4().hex)
        self._spec_ref = backend.ray.put(self.spec)
        self.last_chunks: list[ChunkResult] = []

    def _chunks(self, n: int) -> list[tuple[int, int, int]]:
        """(actor, start, stop) of contiguous chunks, sized by the actors' cores."""
        b = self.backend
        live = [a for a in range(len(b.actors)) if b.alive[a]]
        weights = np.array([b.threads[a] for a in live], dtype=float)
        edges = np.round(np.cumsum(np.concatenate([[0.0], weights])) / weights.sum() * n)
        out = [(a, int(lo), int(hi)) for a, lo, hi in zip(live, edges[:-1], edges[1:],
                                                          strict=True)]
        return [c for c in out if c[2] > c[1]]

    def evaluate(self, params: np.ndarray, rng: np.random.Generator) -> RolloutResult:
        ray, b = self.backend.ray, self.backend
        params = np.asarray(params, dtype=float)
        n = params.shape[0]
        state = rng.bit_generator.state
        pending = deque((lo, hi) for _, lo, hi in self._chunks(n))
        attempts: dict[int, int] = {}
        inflight: dict[Any, tuple[int, int, int]] = {}
        results: list[ChunkResult] = []
        busy: set[int] = set()
        while pending or inflight:
            while pending:
                free = [a for a in range(len(b.actors)) if b.alive[a] and a not in busy]
                if not free:
                    break
                a = max(free, key=lambda x: b.threads[x])
                lo, hi = pending.popleft()
                attempts[lo] = attempts.get(lo, 0) + 1
                inflight[b.actors[a].rollouts.remote(self._spec_ref, params[lo:hi], state, n,
                                                     lo)] = (lo, hi, a)
                busy.add(a)
            ready, _ = ray.wait(list(inflight), num_returns=1)
            for ref in ready:
                lo, hi, a = inflight.pop(ref)
                busy.discard(a)
                try:
                    results.append(ray.get(ref))
                except ray.exceptions.RayActorError:
                    b.recover(a)
                    if attempts[lo] >= b.max_attempts:
                        raise RuntimeError(f"rollouts {lo}-{hi}: the Ray worker died "
                                           f"{attempts[lo]} times") from None
                    pending.appendleft((lo, hi))
        results.sort(key=lambda c: c.start)
        states = [c.rng_state for c in results]
        if any(s != states[0] for s in states[1:]):
            raise RuntimeError("rollout chunks drew different numbers of episode seeds; "
                               "the task's episodes cannot be split (see locoadapt.parallel.rng)")
        rng.bit_generator.state = states[0]
        self.last_chunks = results
        cat = np.concatenate
        return RolloutResult(
            rewards=cat([c.rewards for c in results]),
            terms={k: cat([c.terms[k] for c in results]) for k in results[0].terms},
            metrics={k: cat([c.metrics[k] for c in results]) for k in results[0].metrics},
            unstable=cat([c.unstable for c in results]),
            episode=None,
        )
