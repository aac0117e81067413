"""Old spellings of experiment files and options, accepted for one release.

Each use prints one line to stderr naming where it was found, the old
spelling and the new one; the file or option then behaves as if written the
new way.
"""

from __future__ import annotations

import sys

__all__ = ["warn_deprecated"]


def warn_deprecated(where: str, old: str, new: str) -> None:
    """Print ``mrisim: deprecated: WHERE: OLD -> NEW ...`` (one line, stderr).

    Parameters
    ----------
    where : str
        The file (or the option, ``--out``) that uses the old spelling.
    old, new : str
        The old spelling and the one to use instead.
    """
    print(
        f"mrisim: deprecated: {where}: {old} -> {new} (the old spelling goes in the next release)",
        file=sys.stderr,
    )
