"""What every benchmark prints the same way: verdicts and package versions."""

from __future__ import annotations

from importlib import metadata as importlib_metadata


def pass_mark(ok: bool) -> str:
    """A coloured PASS/FAIL for rich output."""
    return "[green]PASS[/green]" if ok else "[red]FAIL[/red]"


def version(name: str, missing: str = "not installed") -> str:
    try:
        return importlib_metadata.version(name)
    except importlib_metadata.PackageNotFoundError:
        return missing
