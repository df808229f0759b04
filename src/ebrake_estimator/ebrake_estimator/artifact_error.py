"""The error every model-artifact loader raises: it names the file and the problem."""

from __future__ import annotations

from pathlib import Path


class ArtifactError(RuntimeError):
    """A model artifact is missing, unreadable or incompatible; the message names the path and the problem."""

    def __init__(self, path: str | Path, problem: str) -> None:
        super().__init__(f"model artifact {path}: {problem}")
        self.path = Path(path)
        self.problem = problem
