"""The files trackmpc writes: atomic, readable by others, standard JSON, in managed folders.

* Atomic writes (:func:`atomic_write_bytes`, :func:`atomic_write_text`): a temporary file in the
  destination folder is flushed and renamed over the destination, so an interrupted run never
  leaves a truncated file; it gets the permissions ``open()`` would give (``0o666 & ~umask``).
* JSON: :func:`to_json_text` writes standard JSON (RFC 8259): non-finite numbers become
  ``null``, NumPy values numbers and lists, enums their values, other objects their text.
  Every JSON file trackmpc writes goes through it.
* Output folders: :class:`OutputFolder` keeps a manifest, ``.trackmpc-manifest.json``, of the
  files trackmpc wrote into a folder; only those are trackmpc's to overwrite or resume from, and
  any other existing file is never replaced (:class:`~trackmpc.errors.OutputExistsError`).
"""

from __future__ import annotations

import enum
import json
import math
import os
import tempfile
from collections.abc import Iterable, Mapping
from pathlib import Path, PurePath
from typing import Any

import numpy as np

from trackmpc.errors import OutputExistsError

__all__ = [
    "MANIFEST_NAME",
    "OutputFolder",
    "atomic_write_bytes",
    "atomic_write_text",
    "claim_file",
    "json_ready",
    "to_json_text",
]

#: Name of the manifest file of an output folder.
MANIFEST_NAME = ".trackmpc-manifest.json"
_MANIFEST_FORMAT = 1


def _umask() -> int:
    """The process's umask, read without changing it where the system allows."""
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o022)  # no other way to read it: set and restore at once
    os.umask(mask)
    return mask


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` via a temporary file in the same folder and a rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def atomic_write_text(path: str | Path, text: str) -> None:
    """Text variant of :func:`atomic_write_bytes` (UTF-8)."""
    atomic_write_bytes(path, text.encode("utf-8"))


def json_ready(value: Any) -> Any:
    """``value`` as plain JSON data (module docstring): non-finite numbers become None."""
    if isinstance(value, bool) or value is None or isinstance(value, str):
        return value
    if isinstance(value, enum.Enum):
        return json_ready(value.value)
    if isinstance(value, (int, np.integer)) and not isinstance(value, np.bool_):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, Mapping):
        return {str(k): json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, set, frozenset, np.ndarray)):
        return [json_ready(v) for v in (value.tolist() if isinstance(value, np.ndarray) else value)]
    if isinstance(value, PurePath):
        return str(value)
    return str(value)


def to_json_text(value: Any, indent: int | None = 2) -> str:
    """Standard JSON text of ``value`` (see :func:`json_ready`)."""
    return json.dumps(json_ready(value), indent=indent, allow_nan=False)


class OutputFolder:
    """An output folder with a manifest of the files trackmpc wrote there (module docstring).

    Parameters
    ----------
    root : str or Path
        The folder; created if absent.
    overwrite : bool
        Remove the files the manifest lists first (no other file is touched).
    resume : bool
        Keep the listed files (the caller skips work whose outputs exist).
    option_hint : str
        How the caller's user asks for ``overwrite``/``resume``, for the error message
        (``"--overwrite"`` on the command line).

    Raises
    ------
    OutputExistsError
        When the folder holds results (listed files) and neither ``overwrite`` nor ``resume``
        is given; or ``root`` is a file.
    """

    def __init__(
        self,
        root: str | Path,
        *,
        overwrite: bool = False,
        resume: bool = False,
        option_hint: str = "--overwrite (or --resume where offered)",
    ) -> None:
        if overwrite and resume:
            raise ValueError("overwrite and resume contradict each other: choose one")
        self.root = Path(root)
        if self.root.exists() and not self.root.is_dir():
            raise OutputExistsError(f"output folder {self.root} is a file: choose a folder")
        self._files: list[str] = self._read_manifest()
        existing = [f for f in self._files if (self.root / f).is_file()]
        if existing and not (overwrite or resume):
            shown = ", ".join(existing[:3]) + (", ..." if len(existing) > 3 else "")
            raise OutputExistsError(
                f"output folder {self.root} already holds results written by trackmpc "
                f"({len(existing)} files: {shown}); choose another --out or pass {option_hint}"
            )
        if overwrite:
            self._remove(existing)
            self._files = []
        self.root.mkdir(parents=True, exist_ok=True)
        self._save()

    # -- manifest -------------------------------------------------------------------------------
    @property
    def manifest_path(self) -> Path:
        """The manifest file."""
        return self.root / MANIFEST_NAME

    @property
    def files(self) -> tuple[str, ...]:
        """Relative paths (POSIX form) of the files trackmpc wrote or is writing here."""
        return tuple(self._files)

    def _read_manifest(self) -> list[str]:
        try:
            data = json.loads(self.manifest_path.read_text())
        except FileNotFoundError:
            return []
        except (OSError, ValueError) as exc:
            raise OutputExistsError(
                f"the manifest {self.manifest_path} is unreadable ({exc}): "
                "remove it or choose another folder"
            ) from None
        files = data.get("files") if isinstance(data, dict) else None
        if not isinstance(files, list) or not all(isinstance(f, str) for f in files):
            raise OutputExistsError(
                f"the manifest {self.manifest_path} is not a trackmpc "
                "manifest: remove it or choose another folder"
            )
        return [f for f in dict.fromkeys(files) if self._safe(f)]

    def _safe(self, rel: str) -> bool:
        """A manifest entry names a file inside the folder (never ``..`` or absolute)."""
        parts = PurePath(rel).parts
        return (
            bool(parts)
            and not PurePath(rel).is_absolute()
            and ".." not in parts
            and rel != MANIFEST_NAME
        )

    def _save(self) -> None:
        atomic_write_text(
            self.manifest_path,
            to_json_text({"trackmpc_manifest": _MANIFEST_FORMAT, "files": self._files}) + "\n",
        )

    def _remove(self, rels: Iterable[str]) -> None:
        folders: set[Path] = set()
        for rel in rels:
            path = self.root / rel
            path.unlink(missing_ok=True)
            folders.update(p for p in path.parents if p != self.root and self.root in p.parents)
        for folder in sorted(folders, key=lambda p: len(p.parts), reverse=True):
            try:
                folder.rmdir()  # only when empty: a user's file keeps its folder
            except OSError:
                pass

    # -- writing --------------------------------------------------------------------------------
    def _key(self, rel: str | PurePath) -> str:
        key = PurePath(rel).as_posix()
        if not self._safe(key):
            raise ValueError(
                f"output path {str(rel)!r} is not allowed: it must be a relative path "
                "inside the output folder"
            )
        return key

    def claim(self, rel: str | PurePath) -> Path:
        """The path of ``rel`` in the folder, listed in the manifest before it is written.

        Raises
        ------
        OutputExistsError
            When the file exists and trackmpc did not write it.
        """
        return self.claim_all([rel])[0]

    def claim_all(self, rels: Iterable[str | PurePath]) -> list[Path]:
        """:meth:`claim` for many paths, checked all before any is listed and listed with one
        write of the manifest (a campaign claims thousands of run files)."""
        keys = [self._key(rel) for rel in rels]
        for key in keys:
            path = self.root / key
            if key not in self._files and path.exists():
                raise OutputExistsError(
                    f"{path} exists and trackmpc did not write it (it is not in "
                    f"{MANIFEST_NAME}); it is never replaced: move it or choose another --out"
                )
        new = [key for key in dict.fromkeys(keys) if key not in self._files]
        if new:
            self._files.extend(new)
            self._save()
        return [self.root / key for key in keys]

    def claim_log(self, rel: str | PurePath) -> Path:
        """:meth:`claim` for a run log: its table and its ``.json`` metadata."""
        self.claim(PurePath(rel).with_suffix(".json"))
        return self.claim(rel)

    def has(self, rel: str | Path) -> bool:
        """True when trackmpc wrote ``rel`` here and it still exists."""
        key = self._key(rel)
        return key in self._files and (self.root / key).is_file()

    def write_bytes(self, rel: str | Path, data: bytes) -> Path:
        """Claim ``rel`` and write ``data`` to it atomically; returns the path."""
        path = self.claim(rel)
        atomic_write_bytes(path, data)
        return path

    def write_text(self, rel: str | Path, text: str) -> Path:
        """Claim ``rel`` and write ``text`` (UTF-8) to it atomically; returns the path."""
        return self.write_bytes(rel, text.encode("utf-8"))

    def write_json(self, rel: str | Path, value: Any) -> Path:
        """Claim ``rel`` and write ``value`` as standard JSON (:func:`to_json_text`)."""
        return self.write_text(rel, to_json_text(value) + "\n")

    def __repr__(self) -> str:
        return f"OutputFolder({str(self.root)!r}, {len(self._files)} files)"


def claim_file(path: str | Path) -> Path:
    """A single output file the user names (``--mcap run.mcap``), claimed in its folder.

    The file joins the manifest of the folder it is in, like every output of trackmpc: a file
    trackmpc wrote there before is replaced, one it did not write is refused
    (:class:`~trackmpc.errors.OutputExistsError`) -- call this before the work that produces it.
    """
    path = Path(path)
    return OutputFolder(path.parent, resume=True).claim(path.name)
