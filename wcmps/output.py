"""Output folders that lose nothing and mix nothing.

Every command that writes a result folder OUT goes through :class:`OutputFolder`:

- OUT is either new (absent, or an empty folder) or holds an earlier output of the same kind
  (``run``, ``campaign``): the marker file ``OUT/.wcmps`` names the kind (a ``run.json`` also
  marks an older run). Such an output is replaced only when asked (``overwrite``); a folder
  that holds anything else (the user's own files, another kind of output) is never replaced.
- The marker is also the lock: the writer holds an exclusive ``flock`` on it for as long as it
  writes, so a second writer into the same OUT is refused with one line. The kernel releases
  the lock when the writer dies (even by kill -9), so a stopped run never blocks a later one.
- A fresh output is written in the sibling ``OUT.partial`` and moved into OUT at the end. An
  older output in OUT is removed only when the new one is complete; a new output that failed
  or was interrupted is moved into OUT only if OUT held nothing (otherwise it stays in
  OUT.partial and OUT keeps the older result).

Nothing here deletes a file it did not write: inputs (a scene inside OUT) are refused as
foreign unless they are the known files of an earlier output, whose content the new output
carries again (a run copies its scene text).
"""

from __future__ import annotations

import errno
import fcntl
import json
import os
import shutil
from pathlib import Path

from .errors import SceneError

MARKER = ".wcmps"
PARTIAL_SUFFIX = ".partial"

# the entries each kind of output may hold (anything else in OUT is someone else's)
KNOWN_ENTRIES = {
    "run": {MARKER, "run.json", "run.json.tmp", "discharge.csv", "scene.toml", "vtk", "checkpoint.pkl",
            "checkpoint.pkl.tmp", "observables", "wcmps.log",
            "front.csv", "front.png", "front.pdf", "summary.json"},  # `wcmps validate dam_break` adds its comparison
    "campaign": {MARKER, "cases", "report", "report.partial", "wcmps.log"},
}


class OutputError(SceneError):
    """An output folder cannot be used (it is a file, not writable, holds other files, is being
    written by another process). A SceneError so that every layer that reports bad input as one
    line (the command line, a campaign's refused case) reports this one the same way."""


def partial_folder(target: Path) -> Path:
    """Where a fresh output is written until it is complete: the sibling OUT.partial."""
    return target.with_name(target.name + PARTIAL_SUFFIX)


def check_target(target: str | Path, option: str = "--out") -> Path:
    """The absolute OUT path, or an OutputError for one that can never be an output folder
    (empty, the root, a file, under a file)."""
    if str(target) == "":
        raise OutputError(f"{option} is empty; give a folder name")
    path = Path(os.path.abspath(os.path.expanduser(str(target))))
    if path.name == "":
        raise OutputError(f"{option} {target} is the root folder; give a folder of its own")
    if path.exists() and not path.is_dir():
        raise OutputError(f"{option} {target} is a file, not a folder")
    for parent in path.parents:
        if parent.exists():
            if not parent.is_dir():
                raise OutputError(f"{option} {target} lies under {parent}, which is a file")
            break
    return path


def _entries(folder: Path) -> set[str]:
    return set(os.listdir(folder)) if folder.is_dir() else set()


def kind_of(folder: Path) -> str | None:
    """The kind of output a folder holds (its marker, or ``run`` for a run.json), else None."""
    marker = folder / MARKER
    if marker.is_file():
        try:
            return json.loads(marker.read_text() or "{}").get("kind")
        except (ValueError, OSError):
            return None
    if (folder / "run.json").is_file():
        return "run"
    if (folder / "cases").is_dir() or (folder / "report").is_dir():
        return "campaign"  # written before campaigns had a marker
    return None


def holds_output(folder: Path) -> bool:
    """True if the folder holds anything besides an (empty) marker: an earlier output."""
    return bool(_entries(folder) - {MARKER})


class OutputFolder:
    """Exclusive, lossless writing of one output folder (module docstring).

    ``open()`` checks OUT, takes the lock and returns the folder to write in: OUT.partial for
    a fresh output; with ``resume``, the stopped output itself (OUT.partial if it is there,
    else OUT). ``commit(complete)`` moves an output from OUT.partial into OUT and returns where
    the output now is; ``release()`` drops the lock.
    """

    def __init__(self, target: str | Path, kind: str, overwrite: bool = False, option: str = "--out",
                 resume: bool = False):
        self.target = check_target(target, option)
        self.kind = kind
        self.overwrite = overwrite
        self.option = option
        self.resume = resume
        self.in_place = False
        self.partial = partial_folder(self.target)
        self._lock_fd: int | None = None
        self._created_target = False
        self.replaced_older = False

    # -------------------------------------------------------------- checks and lock

    def check(self) -> None:
        """Refuse (OutputError, one line) an OUT that this writer may not write: nothing is
        created or changed."""
        target, shown = self.target, f"{self.option} {self.target}"
        if not target.exists():
            return
        entries = _entries(target)
        if not (entries - {MARKER}):
            return
        kind = kind_of(target)
        if kind != self.kind:
            listed = ", ".join(sorted(entries - {MARKER})[:3])
            what = f"a wcmps {kind} output" if kind else f"files that are not a wcmps {self.kind} ({listed})"
            raise OutputError(f"{shown} holds {what}; choose a new or empty folder")
        foreign = sorted(entries - KNOWN_ENTRIES[self.kind])
        if foreign:
            raise OutputError(f"{shown} holds files that are not part of a wcmps {self.kind} "
                              f"({', '.join(foreign[:3])}); wcmps replaces only its own output: "
                              "move them or choose another folder")
        if not self.overwrite and not self.resume:
            raise OutputError(f"{shown} holds an earlier {self.kind}; pass --overwrite to replace it "
                              "(it is replaced only when the new one is complete) or choose another folder")

    def open(self) -> Path:
        """Check, lock, and prepare the folder to write in; return it."""
        self.check()
        self._lock()
        if self.resume:
            self.in_place = not self.partial.is_dir()
            return self.target if self.in_place else self.partial
        if self.partial.exists():
            # we hold OUT's lock, so no live writer owns the partial folder: a stopped run left it
            if not self.overwrite:
                self.release()
                raise OutputError(f"{self.partial} holds an unfinished {self.kind}: continue it with --resume "
                                  f"{self.target}, or pass --overwrite to start again")
            shutil.rmtree(self.partial)
        try:
            self.partial.mkdir()
        except OSError as problem:
            self.release()
            raise OutputError(f"cannot write {self.option} {self.target}: {problem.strerror}") from None
        return self.partial

    def _lock(self) -> None:
        """Create OUT (if new) and its marker, and hold an exclusive flock on the marker."""
        target = self.target
        try:
            if not target.exists():
                target.mkdir(parents=True)
                self._created_target = True
            fd = os.open(target / MARKER, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as problem:
            raise OutputError(f"cannot write {self.option} {target}: {problem.strerror}") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as problem:
            holder = ""
            try:
                holder = f" (pid {json.loads(os.pread(fd, 4096, 0) or b'{}').get('pid')})"
            except ValueError:
                pass
            os.close(fd)
            if problem.errno in (errno.EWOULDBLOCK, errno.EACCES, errno.EAGAIN):
                raise OutputError(f"{self.option} {target} is being written by another wcmps process{holder}; "
                                  "wait for it or choose another folder") from None
            raise OutputError(f"cannot lock {target / MARKER}: {problem.strerror}") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, json.dumps({"kind": self.kind, "pid": os.getpid()}).encode(), 0)
        self._lock_fd = fd

    def release(self) -> None:
        """Drop the lock (the marker stays: it names the kind of output in OUT). A target
        created by this writer that stayed empty is removed again."""
        if self._lock_fd is not None:
            os.close(self._lock_fd)
            self._lock_fd = None
            if self._created_target and not holds_output(self.target):
                (self.target / MARKER).unlink(missing_ok=True)
                try:
                    self.target.rmdir()
                except OSError:
                    pass

    # -------------------------------------------------------------- the swap

    def commit(self, complete: bool) -> Path:
        """Move a fresh output from OUT.partial into OUT: always when OUT held nothing, and
        over an older output only when ``complete``. Returns the folder the output is in."""
        if self.in_place:
            return self.target
        older = holds_output(self.target)
        if older and not complete:
            return self.partial
        trash = self.target.with_name(f"{self.target.name}.old-{os.getpid()}")
        if older:
            # move the older output aside entry by entry (OUT itself stays the same folder,
            # so a shell sitting in it still sees it), then bring the new one in, then delete
            trash.mkdir()
            for name in _entries(self.target) - {MARKER}:
                os.replace(self.target / name, trash / name)
            self.replaced_older = True
        for name in _entries(self.partial):
            os.replace(self.partial / name, self.target / name)
        self.partial.rmdir()
        if older:
            shutil.rmtree(trash)
        return self.target
