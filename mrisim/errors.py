"""The one exception type for bad user input."""

from __future__ import annotations


class MrisimInputError(ValueError):
    """Bad user input: a malformed scenario, a missing file, an impossible value.

    The message is one line that names what was wrong and where (file, field)
    and what is allowed. The CLI prints it and exits with status 2.
    """
