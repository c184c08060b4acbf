"""Find the servos on a Dynamixel bus (the future ``locoadapt servo scan --port P``).

The fast default uses one Protocol 2.0 broadcast ping (every servo answers with its model
number and firmware version, about 0.8 s in all), then reads each found servo's Hardware
Error Status(70). With an explicit ``ids`` range every ID is pinged on its own (each
absent ID costs one packet timeout).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

from locoadapt.errors import UserError
from locoadapt.hardware import control_table as ct
from locoadapt.hardware.dynamixel import PROTOCOL_VERSION, describe_result, open_port, require_sdk


@dataclass(frozen=True)
class ServoInfo:
    """One servo found on the bus."""

    id: int
    model_number: int
    model_name: str
    firmware: int
    hardware_error: int | None
    """Hardware Error Status(70) bits; None if it could not be read."""

    @property
    def hardware_error_text(self) -> str:
        if self.hardware_error is None:
            return "unreadable"
        return ct.describe_hardware_error(self.hardware_error)


def scan(port: str, baud: int = 1_000_000, ids: Iterable[int] | None = None,
         latency_timer_ms: float = 16.0) -> list[ServoInfo]:
    """Servos answering on ``port`` at ``baud``, sorted by ID.

    ``ids=None`` (default): one broadcast ping. Otherwise each ID of ``ids`` (e.g.
    ``range(0, 253)``) is pinged separately. Raises :class:`UserError` for a bad port or
    baud rate; an empty list means nothing answered.
    """
    sdk = require_sdk()
    handler = open_port(port, baud, latency_timer_ms)
    try:
        ph = sdk.PacketHandler(PROTOCOL_VERSION)
        found: dict[int, tuple[int, int]] = {}
        if ids is None:
            data, result = ph.broadcastPing(handler)
            if result == sdk.COMM_SUCCESS:
                found = {int(i): (int(v[0]), int(v[1])) for i, v in data.items()}
            elif result not in (sdk.COMM_RX_TIMEOUT, sdk.COMM_RX_CORRUPT):
                raise UserError(f"broadcast ping on {port} failed: {describe_result(result)}")
        else:
            for dxl_id in ids:
                if not 0 <= int(dxl_id) <= 252:
                    raise UserError(f"servo ID {dxl_id}: expected 0..252")
                model, result, _ = ph.ping(handler, int(dxl_id))
                if result == sdk.COMM_SUCCESS:
                    fw = _read1(sdk, ph, handler, int(dxl_id), ct.FIRMWARE_VERSION.address)
                    found[int(dxl_id)] = (int(model), -1 if fw is None else fw)
        out = []
        for dxl_id in sorted(found):
            model, fw = found[dxl_id]
            bits = _read1(sdk, ph, handler, dxl_id, ct.HARDWARE_ERROR_STATUS.address)
            out.append(ServoInfo(dxl_id, model, ct.MODEL_NAMES.get(model, "unknown"), fw,
                                 bits))
        return out
    finally:
        handler.closePort()


def _read1(sdk, ph, handler, dxl_id: int, address: int, attempts: int = 5) -> int | None:
    """One byte, retried (a late reply of the last try is flushed); None if unreadable."""
    for k in range(attempts):
        if k:
            handler.clearPort()
        data, result, _ = ph.readTxRx(handler, dxl_id, address, 1)
        if result == sdk.COMM_SUCCESS and len(data) == 1:
            return int(data[0])
    return None


def format_scan(servos: list[ServoInfo], port: str, baud: int) -> str:
    """A small table of the scan result."""
    lines = [f"{len(servos)} servo(s) on {port} at {baud:,} baud"]
    if servos:
        lines.append(f"{'ID':>4}  {'model':>5}  {'name':<11} {'firmware':>8}  hardware error")
        for s in servos:
            lines.append(f"{s.id:>4}  {s.model_number:>5}  {s.model_name:<11} {s.firmware:>8}  "
                         f"{s.hardware_error_text}")
    return "\n".join(lines)
