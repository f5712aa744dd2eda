"""The one error type that reaches a user: a clear message, no traceback.

Anything a user supplies (a mission, a terrain file, a CLI flag, a results
file) that is wrong raises :class:`UserError` with a message that names the
file (and line or key where there is one) and says what to do.  The CLI
prints it as ``rocky7: error: MESSAGE`` and exits with status 1.
"""

from __future__ import annotations


class UserError(Exception):
    """Bad input from the user. ``str(err)`` is the whole message shown."""

    def __init__(self, message: str, *, hint: str | None = None) -> None:
        super().__init__(message)
        self.message = message
        self.hint = hint

    def __str__(self) -> str:
        return self.message if not self.hint else f"{self.message}\n  hint: {self.hint}"
