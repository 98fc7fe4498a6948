"""Errors of the bag layer, one class per way a bag can fail (as rosbags' ReaderError/WriterError).

Every class derives from :class:`BagError`, itself a :class:`HybridNavError`, so the
``hybrid-nav`` CLI reports them as bad input (exit 2) and the nodes log them and exit non-zero.
Each message names the bag and says what is wrong, never just "cannot read".
"""

from __future__ import annotations

from ..errors import HybridNavError


class BagError(HybridNavError):
    """Base class: something about a bag (path, metadata, storage, content) is unusable."""

    def __init__(self, path: object, problem: str) -> None:
        self.path = str(path)
        self.problem = problem
        super().__init__(f'bag {self.path}: {problem}')


class BagReadError(BagError):
    """The bag cannot be opened or read: missing, truncated, corrupted or of unknown format."""


class BagVersionError(BagReadError):
    """The metadata.yaml version is outside the supported range (4-9)."""


class BagEmptyError(BagReadError):
    """The bag (or the selected part of it) yields no messages, or fewer than metadata counts."""


class BagTopicError(BagError):
    """A requested topic is not in the bag (the message lists the topics that are)."""


class BagTypeError(BagError):
    """A message type has no definition in the bag nor in the fallback typestore."""


class BagWriteError(BagError):
    """A bag cannot be created or written (target exists, topic registered twice, ...)."""
