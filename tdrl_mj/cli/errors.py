"""The command layer's one error type, and the library errors it reports the same way.

A `CliError` is a user's mistake found by the command layer itself (a bad count, an unknown
method). Library code raises ordinary exceptions instead; those listed in `USER_ERRORS` are
always the user's (a bad map, priors or results directory), so `tdrl_mj.cli.main` prints any
of them as one line and exits 2. A `ValueError` may be a bug, so it is turned into a
`CliError` only where a validator knows it came from the user's input (`reported`).
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

from tdrl_mj.agents.sb3.model import PretrainedError, SB3MissingError
from tdrl_mj.agents.tdrl.priors import PriorsError
from tdrl_mj.experiments.executor import ExecutorStartError
from tdrl_mj.experiments.store import StoreError
from tdrl_mj.experiments.tasks import TaskError
from tdrl_mj.world.layout import LayoutError
from tdrl_mj.world.mapfiles import MapFileError


class CliError(Exception):
    """An expected, user-facing failure: printed as one line, exit status 2."""


USER_ERRORS: tuple[type[Exception], ...] = (CliError, LayoutError, PriorsError, StoreError,
                                            TaskError, ExecutorStartError, FileNotFoundError,
                                            MapFileError, PretrainedError, SB3MissingError)
"""Printed by `main` as ``tdrl-mj: error: <first line>``, exit status 2."""


def first_line(exc: BaseException) -> str:
    """The message a user sees: the exception's first line (its type when it has none)."""
    text = str(exc)
    return text.splitlines()[0] if text else type(exc).__name__


@contextlib.contextmanager
def reported(*kinds: type[Exception]) -> Iterator[None]:
    """Turn `kinds` raised inside the block into a one-line `CliError` (user input only)."""
    try:
        yield
    except kinds as exc:
        raise CliError(first_line(exc)) from None
