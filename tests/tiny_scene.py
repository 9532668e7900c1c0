"""A tiny scene for the tests of long runs (checkpoints, resume, fuzzing), and a TOML writer.

TINY: a dam break of 216 fluid particles in a closed 0.8 x 0.3 x 0.6 m tank, steps of about
2 ms, a frame every 0.02 s and a checkpoint every 0.05 s of simulated time.
"""

from __future__ import annotations

import json

from rheosph.scene.load import _show

TINY = {
    "name": "tiny",
    "particles": {"spacing": 0.05},
    "fluid": [{"shape": "box", "min": [0.0, 0.0, 0.0], "max": [0.3, 0.3, 0.3]}],
    "boundary": [{"type": "box", "min": [0.0, 0.0, 0.0], "max": [0.8, 0.3, 0.6], "open_top": False}],
    "time": {"end": 0.3, "dt_max": 2.0e-3},
    "neighbors": {"sort_every": 4},
    "output": {"interval": 0.02, "checkpoint_interval": 0.05},
}


def to_toml(data: dict) -> str:
    """A TOML document of a scene-shaped dict: top-level values, then tables (``[name]``, flat)
    and arrays of tables (``[[name]]``); values as ``rheosph.scene.load._show`` writes them."""
    head, body = [], []
    for k, v in data.items():
        key = json.dumps(str(k))
        flat = isinstance(v, dict) and not any(isinstance(x, dict) or isinstance(x, list) and any(
            isinstance(y, dict) for y in x) for x in v.values())
        if flat:
            body.append(f"[{key}]")
            body += [f"{json.dumps(str(a))} = {_show(b)}" for a, b in v.items()]
        elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            for item in v:
                body.append(f"[[{key}]]")
                body += [f"{json.dumps(str(a))} = {_show(b)}" for a, b in item.items()]
        else:
            head.append(f"{key} = {_show(v)}")
    return "\n".join(head + body) + "\n"
