"""One error type for bad input: the CLI turns it into a one-line message and exit code 2."""


class InputError(ValueError):
    """Bad user input (file, parameter, config). The message is one line naming the input
    and what is expected; callers must not wrap it in a traceback."""


def one_line(text: object, limit: int = 300) -> str:
    """``text`` as one line of at most ``limit`` characters (a message quoting user input
    must not spill over several lines or flood the terminal)."""
    s = " ".join(str(text).split())
    return s if len(s) <= limit else s[:limit - 3] + "..."
