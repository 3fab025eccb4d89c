"""Errors raised for bad user input, before anything is compiled."""

from __future__ import annotations


class JaxocpInputError(ValueError):
    """Bad user input: the message names the field and the allowed range."""
