"""The base class of the errors in what a user gave (a file, an argument, a setting, a name).

The scripts print a :class:`UserError` as one line, ``error: <message>``, and exit with status 2
(:func:`grasp_env.cli.run_script`); any other exception is a bug and keeps its traceback. So an error class
of the project whose cause is the user's input derives from it (the store's ``DatasetError``, the config
loader's ``ConfigError``, the learner's checkpoint errors, ...), and validation that checks what a user typed
raises it; a ValueError deeper in the code stays a ValueError.
"""

from __future__ import annotations


class UserError(ValueError):
    """Bad input from the user; the message names the value and what was expected. A ValueError, so code that
    catches ValueError (and the convention "bad input raises ValueError") keeps working."""
