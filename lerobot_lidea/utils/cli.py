"""How every ``lidea-*`` command ends on a user error: one ``<prog>: error: <message>`` line, exit code 2.

Wrap a command's ``main`` with :func:`command`::

    @command("lidea-sim-demos")
    @parser.wrap()
    def main(cfg: SimDemosConfig) -> None: ...

A user error is a bad flag (draccus' decoding errors, or a ``ValueError`` raised while the config is
instantiated, i.e. in ``__post_init__``, which draccus wraps in "Couldn't instantiate class ..."), a missing
or existing file, a ``SystemExit("message")``, or any exception type the command adds with ``user_errors``.
It is printed as one line naming the flag, file or field, without a traceback, and the command exits with
:data:`USAGE_EXIT_CODE`. ``--debug`` (removed from the arguments before parsing) or ``LIDEA_DEBUG=1`` prints
the traceback first. Every other exception is a bug and propagates with its traceback. ``SystemExit`` with an
integer code (``--help``, a validation result) passes through unchanged.

The raised :class:`CommandExit` is a ``SystemExit`` whose ``str()`` is the message, so in-process callers
(tests) can match it.
"""

from __future__ import annotations

import functools
import logging
import os
import sys
import traceback
from collections.abc import Callable, Sequence
from typing import Any, TypeVar

from draccus.utils import DecodingError, ParsingError

USAGE_EXIT_CODE = 2
DEBUG_FLAG = "--debug"
DEBUG_ENV = "LIDEA_DEBUG"

logger = logging.getLogger(__name__)

F = TypeVar("F", bound=Callable[..., Any])


class UsageError(ValueError):
    """A user error raised on purpose by a command (a bad flag, file or state), with a message naming it."""


class CommandExit(SystemExit):
    """Raised by :func:`command` after printing the error line: exit code 2, ``str()`` = the message."""

    def __init__(self, message: str, code: int = USAGE_EXIT_CODE):
        super().__init__(code)
        self.message = message

    def __str__(self) -> str:
        return self.message


# Exception types that are the user's to fix in every command.
USER_ERRORS: tuple[type[BaseException], ...] = (
    ValueError,  # includes UsageError
    FileNotFoundError,
    FileExistsError,
    NotADirectoryError,
    IsADirectoryError,
    PermissionError,
)


def user_cause(error: BaseException) -> BaseException:
    """The error to report from draccus' chain: a config's own error (draccus wraps what ``__post_init__``
    raises in "Couldn't instantiate class ..."), or the decoding error that names the field (not the bare
    ``ValueError`` of the type conversion beneath it)."""
    seen = {id(error)}
    while isinstance(error, ParsingError) and error.__cause__ is not None and id(error.__cause__) not in seen:
        names_the_field = isinstance(error, DecodingError) and "Couldn't instantiate" not in str(error)
        if names_the_field and not isinstance(error.__cause__, ParsingError):
            break
        error = error.__cause__
        seen.add(id(error))
    return error


def error_message(error: BaseException) -> str:
    """The message of the error line (see :func:`user_cause`); a KeyError's key unquoted."""
    cause = user_cause(error)
    if isinstance(cause, KeyError) and cause.args:
        message = str(cause.args[0])
    else:
        message = str(cause) or type(cause).__name__
    return message.strip()


def _debug_requested(argv: list[str] | None) -> bool:
    """Whether ``--debug`` is in ``argv`` (or ``sys.argv``); removes it in place."""
    arguments = sys.argv if argv is None else argv
    start = 1 if argv is None else 0
    found = False
    for index in range(len(arguments) - 1, start - 1, -1):
        if arguments[index] in (DEBUG_FLAG, f"{DEBUG_FLAG}=true", f"{DEBUG_FLAG}=True"):
            del arguments[index]
            found = True
    return found or os.environ.get(DEBUG_ENV, "").lower() in ("1", "true", "yes")


def _user_message(error: BaseException, user_errors: tuple[type[BaseException], ...]) -> str | None:
    """The error line's message if ``error`` is a user error, else None."""
    if isinstance(error, CommandExit):
        return None
    if isinstance(error, SystemExit):
        if isinstance(error.__context__, DecodingError):  # lerobot's parser.wrap printed it, then exit(1)
            return error_message(error.__context__)
        if isinstance(error.code, str):  # SystemExit("message")
            return error.code.strip()
        return None
    if isinstance(error, ParsingError):
        return error_message(error)
    if isinstance(error, USER_ERRORS + user_errors):
        return error_message(error)
    return None


def command(prog: str, user_errors: Sequence[type[BaseException]] = ()) -> Callable[[F], F]:
    """Decorate a command's ``main`` (see the module docstring). ``user_errors``: more exception types that
    are the user's to fix in this command (e.g. a converter's bad-input error)."""
    extra = tuple(user_errors)

    def decorate(main: F) -> F:
        @functools.wraps(main)
        def wrapper(*args: Any, **kwargs: Any) -> Any:
            argv = None
            if args and isinstance(args[0], list | tuple) and all(isinstance(a, str) for a in args[0]):
                argv = list(args[0])
                args = (argv, *args[1:])
            elif isinstance(kwargs.get("argv"), list | tuple):
                argv = kwargs["argv"] = list(kwargs["argv"])
            if argv is not None:
                debug = _debug_requested(argv)
            elif not args and not kwargs:  # a console script: the arguments are sys.argv
                debug = _debug_requested(None)
            else:  # called with a config object
                debug = _debug_requested([])
            try:
                return main(*args, **kwargs)
            except BaseException as error:
                message = _user_message(error, extra)
                if message is None:
                    raise
                context = error.__context__
                already_printed = isinstance(error, SystemExit) and isinstance(context, DecodingError)
                if debug:
                    traceback.print_exception(error)
                else:
                    logger.debug("%s failed", prog, exc_info=error)
                if not already_printed or debug:
                    print(f"{prog}: error: {message}", file=sys.stderr, flush=True)
                raise CommandExit(message) from None

        return wrapper  # type: ignore[return-value]

    return decorate
