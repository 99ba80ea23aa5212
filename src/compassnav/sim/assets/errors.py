"""The one error type of the asset catalog.

Why a type of its own: a house builder must tell "this catalog or model is unusable"
(skip it, count it, or stop with the file named) from a programming error, and every
message names the file it is about so a broken install is fixed in one look.
"""

from __future__ import annotations


class AssetError(ValueError):
    """A catalog file or a model in it is missing, truncated or malformed.

    ``path`` names the file (a ``.sh3f`` archive, or ``archive!/member`` for a file
    inside one), so callers can report or count it without parsing the message.
    """

    def __init__(self, path: str, problem: str):
        super().__init__(f"{path}: {problem}")
        self.path = path
        self.problem = problem
