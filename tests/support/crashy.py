"""A point model whose point x == 2 kills its worker process (a crash, not an exception)."""
import os


def point(params):
    """Summary {"y": 10 x}; at x == 2 the process exits at once, like a segfault would."""
    x = float(params["x"])
    if x == 2.0:
        os._exit(3)
    return {"y": 10.0 * x}, None
