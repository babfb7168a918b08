"""Exceptions raised for bad user input."""


class InputError(ValueError):
    """A file, field or argument given by the user is invalid.

    The message is one line naming the file/field/argument; the CLI prints it
    as is and exits with status 2.
    """
