"""Where a bag may be written: checked once, at the start of a command, before anything is simulated.

A run that would overwrite an earlier bag, or that could only fail at its end (a directory it cannot write),
is refused with an `OutputPathError` naming the option (`--out`, `--record`, `record_path`) and the path.
`overwrite=True` (the commands' `--overwrite`) allows replacing an existing file.
"""

from __future__ import annotations

import os

from ..errors import OutputPathError


def check_output_path(path: str | os.PathLike, option: str, overwrite: bool = False) -> str:
    """The absolute path if a bag can be written there; raises `OutputPathError` otherwise.

    Refused: an empty path, an existing directory, an existing file without `overwrite` or one that is not
    writable, and a path whose nearest existing ancestor is not a writable directory (the missing folders
    in between are created when the bag is opened).  Nothing is created here.
    """
    text = os.fspath(path)
    if not text:
        raise OutputPathError(option, text, "is empty")
    full = os.path.abspath(text)
    if os.path.isdir(full):
        raise OutputPathError(option, text, "is a directory, not a bag file")
    if os.path.lexists(full):
        if not overwrite:
            raise OutputPathError(option, text, "already exists (pass --overwrite to replace it)")
        if not os.access(full, os.W_OK):
            raise OutputPathError(option, text, "exists and is not writable")
        return full
    ancestor = os.path.dirname(full)
    while not os.path.lexists(ancestor):
        ancestor = os.path.dirname(ancestor)
    if not os.path.isdir(ancestor):
        raise OutputPathError(option, text, f"cannot be created: {ancestor} is not a directory")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise OutputPathError(option, text, f"cannot be created: directory {ancestor} is not writable")
    return full


def relative_to_bag(path: str | os.PathLike, bag: str | os.PathLike) -> str:
    """`path` relative to the directory of `bag`, as provenance stores it: a bag moved together with its
    scenario (or a clone of the repository holding both) still names it, and no absolute path of the
    recording machine is kept."""
    return os.path.relpath(os.path.abspath(os.fspath(path)), os.path.dirname(os.path.abspath(os.fspath(bag))))
