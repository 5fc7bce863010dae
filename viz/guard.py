"""Refuse GUI values of the wrong type before viser casts them.

viser casts an incoming value to the type of the element's current value (``float("abc")``) inside
its own websocket handler; a value that does not cast raises there, where no session sees it, and
the browser keeps showing the bad text. :func:`install_update_guard` puts a check in front of that
handler: a value of the wrong type (a string, ``None`` or a list for a number, a number for a text,
NaN or inf anywhere) is dropped, the element is sent back its value in force, and ``refuse`` is
called to tell the user. Values of the right type go on to viser and then to the session's own
range checks (:mod:`viz.limits`).

This uses viser's handler table (``_incoming_handlers``), a private part of viser 1.1; the
protocol-client tests fail loudly if a viser release changes it.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from viser import _messages


def type_problem(current, value) -> str | None:
    """Why ``value`` cannot replace ``current`` (``None`` when it can)."""
    if isinstance(current, bool):
        return None if isinstance(value, bool) else "expected true or false"
    if isinstance(current, int | float):
        if isinstance(value, bool) or not isinstance(value, int | float):
            return "expected a number"
        if not math.isfinite(float(value)):
            return "expected a finite number"
        if isinstance(current, int) and not float(value).is_integer():  # viser would truncate 12.5 to 12
            return "expected a whole number"
        return None
    if isinstance(current, str):
        return None if isinstance(value, str) else "expected text"
    if isinstance(current, tuple):
        if not isinstance(value, list | tuple) or len(value) != len(current):
            return f"expected {len(current)} values"
        for c, v in zip(current, value, strict=True):
            p = type_problem(c, v)
            if p:
                return p
    return None


def install_update_guard(gui, refuse: Callable[[int, object, str, object], None]) -> None:
    """Check every GuiUpdateMessage reaching ``gui`` (a ``client.gui`` or ``server.gui``) for type.

    ``refuse(client_id, handle, reason, value)`` is called for a dropped value, after the element
    has been sent its value in force again.
    """
    iface = gui._websock_interface
    handlers = iface._incoming_handlers.get(_messages.GuiUpdateMessage, [])
    original = gui._handle_gui_updates
    try:
        index = handlers.index(original)
    except ValueError as exc:  # pragma: no cover - only if viser changes its wiring
        raise RuntimeError("viser's GUI update handler was not found: unsupported viser version") from exc

    async def guarded(client_id, message: _messages.GuiUpdateMessage) -> None:
        handle = gui._gui_input_handle_from_uuid.get(message.uuid, None)
        if handle is not None and "value" in message.updates:
            problem = type_problem(handle._impl.value, message.updates["value"])
            if problem is not None:
                iface.queue_message(_messages.GuiUpdateMessage(message.uuid, {"value": handle._impl.value}))
                refuse(client_id, handle, problem, message.updates["value"])
                return
        await original(client_id, message)

    handlers[index] = guarded
