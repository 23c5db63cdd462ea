"""What a long command (a sweep, a campaign) keeps so that ``--resume`` finishes it.

* [`Journal`][ftsmc_pin.resume.Journal]: one JSON line per finished piece of work (a run, a
  draw), written, flushed and fsynced inside a critical section, read back by ``--resume``;
* [`SavedSettings`][ftsmc_pin.resume.SavedSettings]: the settings the runs depend on, one
  JSON round trip, saved in the output folder.
"""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Callable, Hashable, Iterable
from dataclasses import asdict
from pathlib import Path
from typing import Any, ClassVar, Generic, TypeVar

from .errors import SweepError
from .outputs import atomic_write_text, critical, output_error

#: An entry of a `Journal`.
Entry = TypeVar("Entry")


class Journal(Generic[Entry]):
    """A command's journal (``runs.jsonl``): one JSON line per finished entry (a run, a draw),
    written, flushed and fsynced at once inside a `critical` section, so that Ctrl-C, SIGTERM
    or a crash never loses a finished entry nor leaves half a line; ``--resume`` reads it back.

    Args:
        path: the file.
        dump: an entry's line (no newline).
        load: the entry of a line, or None for a line a crash cut (dropped).
        key: what names an entry: a second line of the same key (work run twice, after a
            worker died) counts once, the first one wins.
    """

    def __init__(
        self,
        path: Path,
        dump: Callable[[Entry], str],
        load: Callable[[str], Entry | None],
        key: Callable[[Entry], Hashable],
    ) -> None:
        self.path = path
        self._dump, self._load, self._key = dump, load, key
        self._file: Any = None
        self.keys: set[Hashable] = set()

    def read(self) -> list[Entry]:
        """The journaled entries in the order written, each key once (none: no file)."""
        if not self.path.is_file():
            return []
        entries: dict[Hashable, Entry] = {}
        for line in self.path.read_text(encoding="utf-8").splitlines():
            entry = self._load(line)
            if entry is not None:
                entries.setdefault(self._key(entry), entry)
        return list(entries.values())

    def open(self, entries: Iterable[Entry]) -> None:
        """Rewrite the journal (atomically) with ``entries`` only, which drops a line cut by
        a crash, then keep it open to append to.

        Raises:
            OutputError: the file cannot be written.
        """
        entries = list(entries)
        atomic_write_text(self.path, "".join(self._dump(e) + "\n" for e in entries))
        self.keys = {self._key(e) for e in entries}
        try:
            self._file = open(self.path, "a", encoding="utf-8")
        except OSError as exc:
            raise output_error(exc, self.path) from None

    def append(self, entry: Entry) -> bool:
        """Journal one entry (`open` first); False, and nothing written, if its key is
        journaled already.

        Raises:
            OutputError: the file cannot be written (disk full).
        """
        key = self._key(entry)
        if key in self.keys:
            return False
        with critical():
            try:
                self._file.write(self._dump(entry) + "\n")
                self._file.flush()
                os.fsync(self._file.fileno())
            except OSError as exc:
                raise output_error(exc, self.path) from None
            self.keys.add(key)
        return True

    def close(self) -> None:
        """Close the file (the entries stay journaled)."""
        if self._file is not None:
            self._file.close()
            self._file = None


class SavedSettings:
    """Base of a frozen dataclass of a command's settings, saved as JSON in its output folder
    (``--resume`` continues the command with them): its one JSON round trip. A tuple is
    written as a JSON list and read back as a tuple."""

    #: The command, in errors ("sweep", "campaign").
    KIND: ClassVar[str] = "command"

    def to_json(self) -> str:
        """The settings as JSON."""
        return json.dumps(asdict(self), indent=1)

    def save(self, path: Path, stale: Iterable[Path] = ()) -> Path:
        """Start a new run of the command in ``path``'s folder: remove ``stale`` (the outputs
        of an earlier run there: files or folders), then write the settings to ``path``
        (atomically), all in one `critical` section; returns ``path``."""
        with critical():
            for old in stale:
                if old.is_dir():
                    shutil.rmtree(old, ignore_errors=True)
                else:
                    old.unlink(missing_ok=True)
            return atomic_write_text(path, self.to_json())

    @classmethod
    def from_json(cls, text: str, where: str) -> Any:
        """Settings read from their JSON text (``where`` names the file in errors).

        Raises:
            SweepError: the text is not such settings.
        """
        try:
            data = json.loads(text)
            return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in data.items()})
        except (ValueError, TypeError, KeyError, AttributeError) as exc:
            raise SweepError(
                f"{where} is not a {cls.KIND} configuration ({exc}); it cannot be resumed"
            ) from None
