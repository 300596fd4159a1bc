"""Readable summaries of decoded messages (for `iqa echo`)."""

from __future__ import annotations

from typing import Any

import numpy as np

MAX_ARRAY = 8


def message_summary(msg: Any) -> Any:
    """A JSON-able view of a message; long arrays shortened to their size and first values."""
    if isinstance(msg, np.ndarray):
        if msg.size <= MAX_ARRAY:
            return msg.tolist()
        head = msg.reshape(-1)[:MAX_ARRAY].tolist()
        return {"len": int(msg.size), "dtype": str(msg.dtype), "head": head}
    if isinstance(msg, list | tuple):
        items = [message_summary(x) for x in msg[:MAX_ARRAY]]
        return items if len(msg) <= MAX_ARRAY else {"len": len(msg), "head": items}
    if hasattr(msg, "__dataclass_fields__"):
        return {k: message_summary(getattr(msg, k)) for k in msg.__dataclass_fields__ if k != "__msgtype__"}
    return msg
