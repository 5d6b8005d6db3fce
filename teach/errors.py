"""The errors a user of ``teach`` can see.

::

    TeachError
    ├── ConfigError          a config file or --set override is wrong (names the key)
    └── TakeError            a take folder's file is wrong (names file, row and column)

Drivers and the robot side have their own trees (``drivers.errors``, ``robot.errors``);
the CLI turns any of them into one line on stderr and exit code 2.
"""

from __future__ import annotations

from pathlib import Path


class TeachError(Exception):
    """Root of the errors that ``teach`` reports to the user as one line."""


class ConfigError(TeachError, ValueError):
    """A configuration file or override is wrong."""


class TakeError(TeachError, ValueError):
    """A file of a take folder is missing or malformed."""

    def __init__(
        self,
        path: Path | str,
        message: str,
        *,
        row: int | None = None,
        column: str | None = None,
    ) -> None:
        self.path = Path(path)
        self.row = row
        self.column = column
        where = str(self.path)
        if row is not None:
            where += f", row {row}"
        if column is not None:
            where += f", column '{column}'"
        super().__init__(f"{where}: {message}")
