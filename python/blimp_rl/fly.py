"""Flying a real blimp (or a served simulator) over its link, as ``blimp fly``
does: the GP learner learning online behind the link failsafe, with
checkpoints and resuming, or a fixed controller (``pd2t2``, ``dp``,
``constant:U``, ``model:PATH``)."""

from __future__ import annotations

import json
import os
import warnings
from typing import Any, Dict, Optional, Union

from blimp_rl import _native
from blimp_rl.config import ConfigLike, config_arguments

PathLike = Union[str, "os.PathLike[str]"]


def fly(
    link: str,
    *,
    controller: str = "learner",
    seconds: float = 300.0,
    hold_seconds: float = 0.0,
    checkpoint_every: float = 30.0,
    link_timeout: float = 1.0,
    speed: float = 1.0,
    seed: int = 0,
    resume: Optional[PathLike] = None,
    out: Optional[PathLike] = None,
    force: bool = False,
    key_file: Optional[PathLike] = None,
    insecure: bool = False,
    config: ConfigLike = None,
    cache: PathLike = _native.DEFAULT_CACHE_DIR,
    dpi: int = 100,
) -> Dict[str, Any]:
    """Fly the blimp at ``link`` (``udp://HOST:PORT``,
    ``serial:///dev/ttyUSB0?baud=115200``, ``mavlink+udp://HOST:PORT``, ...)
    for ``seconds`` of learning plus ``hold_seconds`` of the frozen policy,
    writing ``blimp fly``'s files into ``out``; returns its ``summary.json``.

    The link key is ``key_file``'s, else ``$BLIMP_LINK_KEY``'s;
    ``insecure=True`` speaks the unauthenticated protocol (warned of). The
    flight runs to its end: a ``KeyboardInterrupt`` is seen after it.
    Settings that cannot work raise ``ValueError``; a blimp that cannot be
    reached, ``RuntimeError``."""
    path, text = config_arguments(config)
    summary, said = _native.fly(
        str(link),
        controller=str(controller),
        seconds=float(seconds),
        hold_seconds=float(hold_seconds),
        checkpoint_every=float(checkpoint_every),
        link_timeout=float(link_timeout),
        speed=float(speed),
        seed=int(seed),
        resume=None if resume is None else os.fspath(resume),
        out=None if out is None else os.fspath(out),
        force=bool(force),
        key_file=None if key_file is None else os.fspath(key_file),
        insecure=bool(insecure),
        path=path,
        json=text,
        cache=os.fspath(cache),
        dpi=int(dpi),
    )
    for warning in said:
        warnings.warn(warning, RuntimeWarning, stacklevel=2)
    return json.loads(summary)
