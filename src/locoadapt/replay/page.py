"""The replay page: one self-contained HTML file that opens from disk, offline.

Everything is inline: three.js (vendored, deflated + base64, imported from blob: URLs), the
scene (:func:`locoadapt.replay.scene.export_scene`), the trials' frames and the page's code
(``assets/replay.js``, ``assets/replay.css``). The frames are quantized to integers (steps in
:data:`QUANTUM`: 0.01 mm, 1e-5 rad, ...), delta-coded along time per column, deflated and
base64-encoded; the page inflates them with the browser's ``DecompressionStream``.
"""

from __future__ import annotations

import base64
import json
import re
import zlib
from collections.abc import Sequence
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from locoadapt.io import write_text_atomic
from locoadapt.replay.recording import Recording, TrialTrack

QUANTUM = {"time_s": 1e-4, "body_pos": 1e-5, "rpy": 1e-5, "joint_pos": 1e-5,
           "frequency_hz": 1e-4, "tracking_error": 1e-5, "heading_error": 1e-4,
           "module_output": 1e-4, "motor_performance": 1e-3, "progress_m": 1e-4,
           "section": 1.0}
"""Quantization step of each channel in the page (its unit: s, m, rad, Hz, ...)."""
MISSING = -(2**31)
"""The integer that stands for NaN (no value)."""
TRIAL_COLORS = ("#d62728", "#1f77b4", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b",
                "#e377c2", "#17becf")


def _asset(name: str) -> str:
    return resources.files("locoadapt.replay").joinpath("assets", name).read_text("utf-8")


def _packed(text: str | bytes) -> str:
    raw = text.encode("utf-8") if isinstance(text, str) else text
    return base64.b64encode(zlib.compress(raw, 9)).decode("ascii")


def _encode(values: np.ndarray, step: float) -> np.ndarray:
    """(F, C) values -> (C, F) int32 deltas along time (NaN -> :data:`MISSING`)."""
    v = np.asarray(values, float).reshape(values.shape[0], -1)
    q = np.where(np.isfinite(v), np.round(np.nan_to_num(v) / step), MISSING)
    q = np.clip(q, MISSING, 2**31 - 1).astype(np.int64).astype(np.int32).T
    out = q.copy()
    with np.errstate(over="ignore"):
        out[:, 1:] = q[:, 1:] - q[:, :-1]          # wraps like the page's int32 sums
    return out


def encode_trials(tracks: Sequence[TrialTrack]) -> tuple[list[dict[str, Any]], bytes]:
    """Per trial the layout of its columns in the blob, and the blob (int32, little-endian,
    not yet deflated)."""
    parts: list[np.ndarray] = []
    offset = 0
    layouts = []
    for t in tracks:
        cols: dict[str, Any] = {}
        arrays = {"time_s": t.time_s, "body_pos": t.body_pos, "rpy": t.rpy,
                  "joint_pos": t.joint_pos, **t.channels}
        for name, values in arrays.items():
            step = QUANTUM.get(name, 1e-4)
            enc = _encode(np.asarray(values), step)
            cols[name] = {"offset": offset, "cols": int(enc.shape[0]), "step": step}
            parts.append(enc.ravel())
            offset += enc.size
        layouts.append({"label": t.label, "controller": t.controller, "trial": t.trial,
                        "status": t.status, "reason": t.reason, "source": t.source,
                        "body_pose": t.body_pose, "finished_at_s": t.finished_at_s,
                        "frames": t.n_frames, "columns": cols})
    blob = np.concatenate(parts).astype("<i4").tobytes() if parts else b""
    return layouts, blob


def _script_json(obj: Any) -> str:
    return json.dumps(obj, separators=(",", ":")).replace("</", "<\\/")


def build_page(recording: Recording, tracks: Sequence[TrialTrack], scene: dict[str, Any],
               title: str, sections: Sequence[dict[str, Any]] = ()) -> str:
    """The HTML of the replay of ``tracks`` (of ``recording``) in ``scene``."""
    layouts, blob = encode_trials(tracks)
    for k, lay in enumerate(layouts):
        lay["color"] = TRIAL_COLORS[k % len(TRIAL_COLORS)]
    meta = {"title": title, "robot": recording.robot, "joint_names": list(recording.joint_names),
            "modules": list(recording.modules), "rate_hz": recording.rate_hz,
            "sections": list(sections), "missing": MISSING, "trials": layouts, "scene": scene}
    template = _asset("replay.html")
    fill = {"TITLE": title.replace("&", "&amp;").replace("<", "&lt;"),
            "CSS": _asset("replay.css"),
            "THREE_CORE": _packed(_asset("three.core.min.js")),
            "THREE_MODULE": _packed(_asset("three.module.min.js")),
            "META": _script_json(meta), "DATA": _packed(blob), "APP": _asset("replay.js")}
    return re.sub(r"\{\{([A-Z_]+)\}\}", lambda m: fill[m.group(1)], template)


def write_page(path: Path, recording: Recording, tracks: Sequence[TrialTrack],
               scene: dict[str, Any], title: str,
               sections: Sequence[dict[str, Any]] = ()) -> Path:
    """Write the page atomically (see :func:`build_page`)."""
    return write_text_atomic(path, build_page(recording, tracks, scene, title, sections))
