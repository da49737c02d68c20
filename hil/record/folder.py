"""The folder a command writes into: refused when it holds anything (another run's files
would mix with the new ones) unless the user says to overwrite it, emptied then; a new one
beside another when none is given."""

from __future__ import annotations

import shutil
from pathlib import Path

from hil.errors import ConfigError


def check_folder(out: Path | None, overwrite: bool = False, flag: str = "--out") -> None:
    """Refuse (ConfigError, one line, nothing touched) a folder that is a file, or one that
    holds anything unless ``overwrite``."""
    if out is None:
        return
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ConfigError(f"{flag} '{out}' is a file, not a folder; choose another")
    if out.is_dir() and not overwrite and any(out.iterdir()):
        raise ConfigError(f"{flag} '{out}' is not empty; choose a new folder, or give "
                          "--overwrite to remove its contents first")


def empty_folder(folder: Path) -> None:
    """Remove what ``folder`` holds (ConfigError, one line, when it cannot)."""
    try:
        for entry in Path(folder).iterdir():
            if entry.is_dir() and not entry.is_symlink():
                shutil.rmtree(entry)
            else:
                entry.unlink()
    except OSError as exc:
        raise ConfigError(f"--overwrite: cannot empty '{folder}' ({exc.strerror})") from exc


def folder_beside(folder: Path, suffix: str) -> Path:
    """A folder that does not exist yet beside ``folder``: ``<folder>_<suffix>``, else
    ``<folder>_<suffix>_2``, ``_3``, ..."""
    folder = Path(folder)
    new = folder.with_name(f"{folder.name}_{suffix}")
    n = 1
    while new.exists():
        n += 1
        new = folder.with_name(f"{folder.name}_{suffix}_{n}")
    return new
