"""Error types shared by every stage.

An ``InputError`` is the user's fault (a bad file, option or query): the CLI
prints its message on one line and exits with code 2.
"""


class InputError(ValueError):
    """Bad input: a malformed file, an unsupported element or an impossible option."""
