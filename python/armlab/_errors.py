"""armlab's exceptions (raised by the native module and the Python API alike).

- ``ArmlabError``: every error armlab raises itself;
- ``ScenarioError`` (also a ``ValueError``): bad input, found before anything runs: a scenario
  file, a ``set=`` value, a suite folder, a sweep file (the message names the file, the line and
  column, the key and what was expected);
- ``ControllerError``: a Python controller that is not usable (its ``params``, ``rate`` or
  ``name``) or that failed during a run: it raised (the exception is the ``__cause__``), returned
  a command of the wrong shape or kind, or could not be copied. ``controller`` is its name, ``t``
  the control instant in s (``None`` before the run);
- ``LogError``: an MCAP log could not be written.

Ctrl-C raises ``KeyboardInterrupt``, as anywhere in Python.
"""

from __future__ import annotations

from typing import Optional


class ArmlabError(Exception):
    """An error raised by armlab."""


class ScenarioError(ArmlabError, ValueError):
    """Bad input (a scenario, a file, a value), refused before anything ran."""


class ControllerError(ArmlabError):
    """A controller that could not be used, or that failed at control instant ``t``."""

    def __init__(self, message: str, controller: Optional[str] = None, t: Optional[float] = None):
        super().__init__(message)
        self.controller = controller
        self.t = t


class LogError(ArmlabError):
    """An MCAP log that could not be written."""
