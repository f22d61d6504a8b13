"""The two failures the command line reports in one line.

``UserError``: the user gave bad input; exit code 2. ``ModelRunError``: a model or a tool
failed on input that passed every check; exit code 1, the message says where its logs are.
Both carry only a message string, so they cross process boundaries (pickle) intact.
Anything else is a bug: the CLI writes its traceback to a log file and names it.
"""


class UserError(Exception):
    """Bad input: a config file, an option value, a missing run or model."""


class ModelRunError(Exception):
    """A model crashed (not the user's input): reported in one line, exit code 1."""
