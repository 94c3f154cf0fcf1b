"""argparse types of the `needle` command: numbers with a limit, refused with a message naming
the text given and the limit (argparse prints it after the option's name and exits 2)."""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from typing import TypeVar

__all__ = ['int_at_least', 'positive_number']

_T = TypeVar('_T')


def _converted(text: str, convert: Callable[[str], _T], expected: str) -> _T:
    """``convert(text)``, or the argparse error 'expected <expected>, got <text>'."""
    try:
        return convert(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'expected {expected}, got {text!r}') from None


def positive_number(what: str = 'a number', limit: str = 'must be > 0') -> Callable[[str], float]:
    """An argparse type: a finite number > 0.

    Args:
        what: what the option takes, for the message on text that is no number
            ('expected <what> > 0, got ...').
        limit: the message on a number out of range ('<limit>, got <text>').
    """

    def parse(text: str) -> float:
        value = _converted(text, float, f'{what} > 0')
        if not (math.isfinite(value) and value > 0.0):
            raise argparse.ArgumentTypeError(f'{limit}, got {text}')
        return value

    return parse


def int_at_least(minimum: int, what: str = 'an integer', subject: str = '') -> Callable[[str], int]:
    """An argparse type: an integer >= `minimum`.

    Args:
        minimum: the smallest value taken.
        what: what the option takes ('expected <what> >= <minimum>, got ...').
        subject: prefix of the out-of-range message ('<subject>must be >= <minimum>, got N').
    """

    def parse(text: str) -> int:
        value = _converted(text, int, f'{what} >= {minimum}')
        if value < minimum:
            raise argparse.ArgumentTypeError(f'{subject}must be >= {minimum}, got {value}')
        return value

    return parse
