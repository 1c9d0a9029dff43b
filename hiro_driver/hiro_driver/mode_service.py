"""The ``set_mode`` service handler shared by the driver and the simulator (ROS glue).

Both nodes hold an object with ``set_mode(mode)`` (raising CommandRejected when refused) and a
``mode`` attribute: the driver's core and the simulator's runner.  One handler answers for both,
so the two nodes cannot drift apart in what ``set_mode`` reports.
"""

from __future__ import annotations

from typing import Any, Protocol

from hiro_driver.errors import CommandRejected
from hiro_interfaces.srv import SetMode


class ModeHolder(Protocol):
    """What ``answer_set_mode`` needs: the driver core or the simulator's runner."""

    @property
    def mode(self) -> Any: ...

    def set_mode(self, mode: int) -> object: ...


def answer_set_mode(
    holder: ModeHolder, request: SetMode.Request, response: SetMode.Response, logger: Any
) -> SetMode.Response:
    """Switch ``holder`` to ``request.mode``; fill ``response`` (success, message, mode now)."""
    try:
        holder.set_mode(request.mode)
        response.success = True
        response.message = f"mode {holder.mode.name}"
    except CommandRejected as err:
        response.success = False
        response.message = str(err)
        logger.warning(f"set_mode({request.mode}) refused: {err}")
    response.mode = int(holder.mode)
    return response
