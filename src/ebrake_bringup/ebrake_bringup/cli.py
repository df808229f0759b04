"""What the command lines share: an argument parser that reports a wrong argument in one line, and the seed type."""

from __future__ import annotations

import argparse


class OneLineParser(argparse.ArgumentParser):
    """Reports a wrong argument in one line on stderr with exit status 2 (the usage stays on ``--help``)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message}\n")


def seed(text: str) -> int:
    """A seed argument: an integer >= 0 (argparse ``type``)."""
    value = int(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {value}")
    return value
