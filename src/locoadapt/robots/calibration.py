"""Calibrations named as such (issue 16, item 5): every constant of a robot that was set so
that the simulation matches a number from the paper.

A calibrated figure is an input, not a result: a report lists each :class:`Calibration` as
"calibrated to ..." and does not count the matched figure as a reproduced claim
(:func:`is_calibrated`). The registry is data, read by the report
(:func:`calibration_lines`) and by tests; a robot's own list lives with its constants
(:data:`locoadapt.robots.morf.CALIBRATIONS`).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass


@dataclass(frozen=True)
class Calibration:
    """One constant set to match a paper figure.

    Attributes:
        name: the constant (where it lives, e.g. ``MORF_DIL.error_reduction``).
        value: its value, as text.
        calibrated_to: the paper's figure it was set to match, with the number.
        how: how the value was chosen (and which command measures it).
        matched_figure: the report's figure that therefore is not a reproduction
            (e.g. ``"dil_settled_frequency"``), or None when no reported figure is matched
            (a dimension).
    """

    name: str
    value: str
    calibrated_to: str
    how: str
    matched_figure: str | None = None


def is_calibrated(figure: str, calibrations: Iterable[Calibration]) -> bool:
    """Whether the report's ``figure`` was matched by a calibration (so it is not a
    reproduced claim)."""
    return any(c.matched_figure == figure for c in calibrations)


def calibration_lines(calibrations: Iterable[Calibration]) -> list[str]:
    """Markdown bullet lines, one per calibration: "name = value: calibrated to ... (how)"."""
    return [f"- `{c.name}` = {c.value}: calibrated to {c.calibrated_to} ({c.how})"
            + ("" if c.matched_figure is None else
               f"; so `{c.matched_figure}` is not counted as a reproduced claim")
            for c in calibrations]
