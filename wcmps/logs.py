"""Logging of the command line: the ``wcmps`` logger, its terminal lines and OUT/wcmps.log.

The terminal shows the lines it always has, on stderr: ``wcmps: message`` (info),
``wcmps: warning: ...``, ``wcmps: error: ...`` and ``wcmps: debug: ...``; a child logger
prints its own last name instead (``wcmps.campaign``: ``campaign: ...``). ``--log-level``
chooses what the terminal shows (``configure``). The output folder's ``wcmps.log``
(``log_to_file``) records every line from debug up whatever the terminal shows, with its time
and level name, so that a run's folder says what happened to it.

Two marks a record may carry (``extra=``):

- ``FILE_ONLY``: the line is for the log files, not the terminal. ``result()`` uses it for
  results, which are printed on stdout (a table, the last line of a run) and logged once more
  for the file: the terminal shows them once.
- ``PLAIN``: no level word on the terminal. The lines that say why a command stopped have
  always read ``wcmps: run stopped: ...`` (exit status 3); they are errors, so that they show
  at every ``--log-level``, without turning into ``wcmps: error: run stopped: ...``.
"""

from __future__ import annotations

import logging
import sys
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

from tqdm import tqdm

LOGGER_NAME = "wcmps"
LOG_FILE = "wcmps.log"
LEVELS = ("debug", "info", "warning", "error")
FILE_FORMAT = "%(asctime)s %(levelname)s %(name)s: %(message)s"
FILE_ONLY = {"wcmps_file_only": True}
PLAIN = {"wcmps_plain": True}

logger = logging.getLogger(LOGGER_NAME)


class TerminalFormatter(logging.Formatter):
    """``NAME: [level: ]message``, NAME the logger's last name; one line (no traceback: the
    log file has it)."""

    def format(self, record: logging.LogRecord) -> str:
        name = record.name.rsplit(".", 1)[-1]
        plain = record.levelno == logging.INFO or getattr(record, "wcmps_plain", False)
        level = "" if plain else f"{record.levelname.lower()}: "
        return f"{name}: {level}{record.getMessage()}"


def _for_the_terminal(record: logging.LogRecord) -> bool:
    return not getattr(record, "wcmps_file_only", False)


class TerminalHandler(logging.Handler):
    """Writes to whatever ``sys.stderr`` is when the record comes (a redirected or captured
    stream), not the stream of the first ``configure()``; on a terminal through ``tqdm.write``,
    which clears a progress bar and draws it again below the line."""

    def __init__(self, level: int = logging.INFO):
        super().__init__(level)
        self.setFormatter(TerminalFormatter())
        self.addFilter(_for_the_terminal)

    def emit(self, record: logging.LogRecord) -> None:
        stream = sys.stderr
        if stream is None:
            return
        try:
            text = self.format(record)
            if is_terminal(stream):
                tqdm.write(text, file=stream)
            else:
                stream.write(text + "\n")
            stream.flush()
        except Exception:
            self.handleError(record)


def is_terminal(stream) -> bool:
    """True for a stream that is a terminal (not a file, a pipe, a closed or captured stream)."""
    try:
        return stream.isatty()
    except (AttributeError, ValueError):
        return False


def configure(level: str = "info") -> logging.Handler:
    """Install the one terminal handler on the ``wcmps`` logger (again: the same handler, at
    the new level) and open the logger to debug, which the log files record. Returns the
    handler."""
    if level not in LEVELS:
        raise ValueError(f"log level {level!r} is not one of {', '.join(LEVELS)}")
    handler = next((h for h in logger.handlers if isinstance(h, TerminalHandler)), None)
    if handler is None:
        handler = TerminalHandler()
        logger.addHandler(handler)
    handler.setLevel(level.upper())
    logger.setLevel(logging.DEBUG)
    return handler


def add_level_option(parser) -> None:
    """``--log-level`` on an argparse parser (every wcmps command that has one)."""
    parser.add_argument("--log-level", choices=LEVELS, default="info", metavar="LEVEL",
                        help="what stderr shows: debug, info (default), warning or error (one-line "
                             "errors show at every level); OUT/wcmps.log records everything from debug up")


@contextmanager
def log_to_file(folder: str | Path) -> Iterator[Path | None]:
    """Append every record of the ``wcmps`` loggers to ``folder/wcmps.log`` (time, level, logger,
    message; tracebacks too) for the duration of the block, then close the file. A folder that
    does not exist gets no log: the log never creates an output folder. The file is created at
    its first record. An exception that leaves the block is recorded in the file, with its
    traceback, before it goes on (the terminal line is the caller's).

    The records are those the logger lets through: from debug up once ``configure()`` ran (the
    command line); a library caller sets the level of ``logging.getLogger("wcmps")`` itself."""
    folder = Path(folder)
    if not folder.is_dir():
        yield None
        return
    path = folder / LOG_FILE
    handler = logging.FileHandler(path, mode="a", encoding="utf-8", delay=True)
    handler.setFormatter(logging.Formatter(FILE_FORMAT))
    logger.addHandler(handler)
    try:
        yield path
    except BaseException as problem:
        if not isinstance(problem, GeneratorExit):
            # to this file only: an enclosing block's file records it when it leaves that block
            handler.handle(logger.makeRecord(logger.name, logging.ERROR, __file__, 0, "stopped by %s: %s",
                                             (type(problem).__name__, problem), sys.exc_info()))
        raise
    finally:
        logger.removeHandler(handler)
        handler.close()


def result(text: str, prefix: str = "", log: logging.Logger = logger) -> None:
    """A result: ``prefix + text`` printed on stdout, ``text`` recorded in the open log files
    (not on the terminal again)."""
    print(prefix + text)
    log.info("%s", text, extra=FILE_ONLY)
