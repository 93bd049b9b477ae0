"""MapFormatError: a map or scenario file that does not parse (shared by the text and ROS readers)."""

from __future__ import annotations

import os


class MapFormatError(ValueError):
    """A map or scenario file that does not parse; the message names the file, line and expectation."""

    def __init__(self, path: str | os.PathLike, line: int | None, message: str):
        self.path, self.line = str(path), line
        where = f"{path}:{line}" if line is not None else f"{path}"
        super().__init__(f"{where}: {message}")
