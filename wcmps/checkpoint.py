"""Checkpoints of a run, the fingerprints that say which run a folder holds, and interruption.

A checkpoint is everything the driver needs to continue a run as if it had never stopped: the
whole :class:`wcmps.solver.State` (pickled as it is, so fields added to it later are carried
without a change here), when each scheduled callback is next due, what the writers have written,
and the scene as it ran. The :class:`wcmps.solver.Constants` are not stored: they are
recomputed from the scene, which the checkpoint holds.

A resumed run is the same run only with the same code and scene: the checkpoint stores
:func:`code_version` (the package version and a hash of its sources) and the scene's
:func:`scene_fingerprint`, and a mismatch refuses the resume with one line.

SIGINT and SIGTERM during a run set a flag (:class:`Interrupts`); the driver looks at it after
each complete step, writes a checkpoint and stops with status "interrupted". A second signal
stops at once (KeyboardInterrupt).
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import pickle
import signal
import threading
from pathlib import Path
from typing import Any, Mapping

from . import __version__
from .output import OutputError

CHECKPOINT_FILE = "checkpoint.pkl"
FORMAT = 1


class RunInterrupted(Exception):
    """Raised after a step by the driver's guard when SIGINT/SIGTERM arrived; the message names
    the signal."""


@functools.lru_cache(maxsize=1)
def code_version() -> str:
    """``<version>+<first 12 hex of the sha256 of the package's .py files>``: two runs with the
    same value ran the same code."""
    digest = hashlib.sha256()
    package = Path(__file__).resolve().parent
    for path in sorted(package.glob("*.py")):
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    return f"{__version__}+{digest.hexdigest()[:12]}"


def plain(obj: Any) -> Any:
    """A frozen scene table (mapping proxies, tuples) as plain dicts and lists."""
    if isinstance(obj, Mapping):
        return {str(k): plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [plain(v) for v in obj]
    return obj


def scene_fingerprint(raw: Mapping, end_time: float) -> str:
    """sha256 of the scene's tables (as checked, overrides included) and the end time."""
    text = json.dumps({"scene": plain(raw), "end_time": float(end_time)}, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def first_difference(a: Any, b: Any, prefix: str = "") -> str:
    """The dotted key where two scene tables first differ ('' when equal)."""
    if isinstance(a, dict) and isinstance(b, dict):
        for key in sorted(set(a) | set(b)):
            name = f"{prefix}.{key}" if prefix else key
            if key not in a or key not in b:
                return name
            found = first_difference(a[key], b[key], name)
            if found:
                return found
        return ""
    return "" if a == b else (prefix or "the scene")


def save(folder: Path, payload: dict) -> Path:
    """Write the checkpoint atomically (a stopped write leaves the previous one)."""
    path = folder / CHECKPOINT_FILE
    temporary = folder / (CHECKPOINT_FILE + ".tmp")
    with open(temporary, "wb") as stream:
        pickle.dump({"format": FORMAT, **payload}, stream, protocol=pickle.HIGHEST_PROTOCOL)
        stream.flush()
        os.fsync(stream.fileno())
    os.replace(temporary, path)
    return path


def load(folder: Path) -> dict:
    """The checkpoint of a run folder; OutputError (one line) if there is none or it is unusable."""
    path = folder / CHECKPOINT_FILE
    if not path.is_file():
        raise OutputError(f"{folder} has no {CHECKPOINT_FILE} to resume from")
    try:
        with open(path, "rb") as stream:
            payload = pickle.load(stream)
    except Exception as problem:  # a truncated or foreign file, or classes that changed
        raise OutputError(f"{path} cannot be read ({type(problem).__name__}: {problem})") from None
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise OutputError(f"{path} is not a wcmps checkpoint of format {FORMAT}")
    return payload


def check_same_code(payload: dict, path: Path) -> None:
    """Refuse a checkpoint written by other code: the resumed run would not be the same run."""
    if payload.get("code_version") != code_version():
        raise OutputError(f"{path / CHECKPOINT_FILE} was written by wcmps {payload.get('code_version')}, "
                          f"this is {code_version()}: a resumed run would differ; start it again with --overwrite")


SIGNALS = (signal.SIGINT, signal.SIGTERM)
_remembered: list[str] = []  # signals that arrived since remember_signals() was called


def _remember(number, frame):
    _remembered.append(signal.Signals(number).name)


def remember_signals() -> None:
    """From now on every SIGINT/SIGTERM is remembered for the life of the process, in a run or
    between runs (instead of ending the process): a run stops at its next step, and the next
    one at its first (``pending_signal``). For a campaign's worker processes, which must answer
    the campaign's SIGTERM with a checkpoint, not by dying, and start no case after it."""
    for number in SIGNALS:
        signal.signal(number, _remember)


def pending_signal() -> str | None:
    """The signal remembered since ``remember_signals`` (None if none, or not remembering)."""
    return _remembered[-1] if _remembered else None


class Interrupts:
    """While active, SIGINT and SIGTERM set ``requested`` (the signal's name) instead of
    stopping the process mid-step; a second one raises KeyboardInterrupt. A signal remembered
    before (``remember_signals``) counts as the first. Outside the main thread (where handlers
    cannot be installed) it does nothing."""

    SIGNALS = SIGNALS

    def __init__(self):
        self.requested: str | None = pending_signal()
        self._previous: dict = {}

    def _handle(self, number, frame):
        if self.requested is not None:
            raise KeyboardInterrupt
        self.requested = signal.Signals(number).name
        if self._previous.get(number) is _remember:
            _remember(number, frame)

    def __enter__(self) -> "Interrupts":
        if threading.current_thread() is threading.main_thread():
            for number in self.SIGNALS:
                self._previous[number] = signal.signal(number, self._handle)
        return self

    def __exit__(self, *exc) -> None:
        for number, handler in self._previous.items():
            signal.signal(number, handler)
        self._previous.clear()
