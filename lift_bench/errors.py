"""The one exception type that means "the user gave bad input".

The CLI turns it into a one-line message and exit code 2; anything else is a bug and
keeps its traceback.
"""


class UserError(Exception):
    """Bad input: a config file, an option value, a missing run or model."""
