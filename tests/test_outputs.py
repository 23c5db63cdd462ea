"""Tests of ftsmc_pin.outputs: atomic files, the output-folder lock, safe names, signals."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from ftsmc_pin.errors import OutputError, OutputInUse, SweepError, UnsafeName
from ftsmc_pin.outputs import (
    OutputLock,
    SignalGuard,
    Terminated,
    atomic_write,
    atomic_write_text,
    critical,
    format_bytes,
    make_output_dir,
    parse_bytes,
    safe_name,
)
from ftsmc_pin.result import Result
from ftsmc_pin.resume import Journal, SavedSettings


def leftovers(folder):
    """Temporary files an atomic write may leave behind if it is broken."""
    return [p.name for p in folder.iterdir() if p.name.startswith(".")]


def test_atomic_write_replaces_whole_file_or_leaves_the_old_one(tmp_path):
    """A failing writer leaves the previous content and no temporary file."""
    target = tmp_path / "a.txt"
    atomic_write_text(target, "first")

    def broken(f):
        f.write(b"partial")
        raise RuntimeError("writer failed")

    with pytest.raises(RuntimeError, match="writer failed"):
        atomic_write(target, broken)
    assert target.read_text() == "first"
    assert leftovers(tmp_path) == []
    atomic_write_text(target, "second")
    assert target.read_text() == "second"
    assert oct(target.stat().st_mode & 0o777) != oct(0o600)  # not mkstemp's private mode


def test_keyboard_interrupt_inside_a_write_leaves_no_partial_file(tmp_path):
    """Ctrl-C in the middle of a write (no guard installed) leaves no file and no temp."""
    target = tmp_path / "r.npz"

    def interrupted(f):
        f.write(b"PK\x03\x04 half a zip")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        atomic_write(target, interrupted)
    assert not target.exists() and leftovers(tmp_path) == []


def test_result_save_is_atomic_and_loads(tmp_path):
    """Result.save writes a loadable file through a temporary name."""
    n, nv = 5, 2
    arrays = {
        name: np.zeros((n, nv))
        for name in (
            "q",
            "v",
            "q_des",
            "v_des",
            "a_des",
            "tau",
            "tau_cmd",
            "tau_d",
            "a",
            "s",
            "d_hat",
            "d_true",
            "obs_error",
        )
    }
    res = Result(t=np.arange(n) * 1e-3, **arrays, controller="c", status="interrupted")
    path = res.save(tmp_path / "c.npz")
    assert Result.load(path).status == "interrupted" and leftovers(tmp_path) == []


@pytest.mark.parametrize(
    "name", ["../escaped", "a/b", "/abs/path", "..", ".hidden", "", "two words", "-rf", "x" * 101]
)
def test_unsafe_names_are_refused(name):
    """Separators, '..', absolute paths, hidden names, spaces and overlong names are refused."""
    with pytest.raises(UnsafeName, match="cannot be used as a file name|must be a string"):
        safe_name(name, "controller name")


def test_safe_names_pass_unchanged():
    for name in ("ftsmc", "ftsmc_eq22", "IV1", "paper_example2.v2", "a+b-c"):
        assert safe_name(name, "name") == name


def test_output_dir_errors(tmp_path):
    """--out '' or an existing file is an OutputError that says what to do."""
    with pytest.raises(OutputError, match="empty"):
        make_output_dir("")
    (tmp_path / "f").write_text("x")
    with pytest.raises(OutputError, match="existing file, not a folder"):
        make_output_dir(tmp_path / "f")
    with pytest.raises(OutputError, match="a file is in the way"):
        make_output_dir(tmp_path / "f" / "sub")


def test_lock_refuses_a_second_process_and_names_the_holder(tmp_path):
    """While this process holds the lock, another process is refused with this PID."""
    code = (
        "import sys\nfrom pathlib import Path\nfrom ftsmc_pin.outputs import OutputLock\n"
        "from ftsmc_pin.errors import OutputInUse\n"
        "try:\n    OutputLock(Path(sys.argv[1])).acquire()\nexcept OutputInUse as e:\n"
        "    print(e.pid, e)\n    sys.exit(3)\n"
    )
    with OutputLock(tmp_path):
        res = subprocess.run(
            [sys.executable, "-c", code, str(tmp_path)], capture_output=True, text=True
        )
        assert res.returncode == 3, res.stderr
        assert res.stdout.split()[0] == str(os.getpid())
        assert f"process {os.getpid()}" in res.stdout
    res = subprocess.run([sys.executable, "-c", code, str(tmp_path)], capture_output=True)
    assert res.returncode == 0  # released: the next process gets it
    assert list(tmp_path.iterdir()) == []  # no lock file left in the folder


def test_lock_is_exclusive_within_one_process_too(tmp_path):
    first = OutputLock(tmp_path).acquire()
    with pytest.raises(OutputInUse):
        OutputLock(tmp_path).acquire()
    first.release()
    OutputLock(tmp_path).acquire().release()


def test_signals_inside_critical_sections_wait_for_the_end():
    """SIGTERM inside a critical section is raised (as Terminated) only when it ends."""
    steps = []
    with SignalGuard() as guard:
        with pytest.raises(Terminated):
            with critical():
                os.kill(os.getpid(), signal.SIGTERM)
                time.sleep(0.05)
                steps.append("finished the write")
        assert steps == ["finished the write"]
        assert guard.received == signal.SIGTERM and guard.exit_status == 143
        with pytest.raises(KeyboardInterrupt) as info:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.05)
        assert not isinstance(info.value, Terminated)
    assert signal.getsignal(signal.SIGTERM) == signal.SIG_DFL  # restored


def _journal(path, signal_on=None):
    """A journal of ``{"k": key, "x": value}`` entries, named by ``k``; writing the entry of
    key ``signal_on`` sends this process SIGTERM first."""
    import json

    def dump(entry):
        if entry["k"] == signal_on:
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(0.05)  # the signal arrives here, inside the append
        return json.dumps(entry)

    def load(line):
        try:
            return json.loads(line)
        except ValueError:
            return None

    return Journal(path, dump, load, lambda e: e["k"])


def test_journal_keeps_a_finished_entry_through_a_signal_and_drops_a_cut_line(tmp_path):
    """An entry whose append a SIGTERM interrupts is written whole (the signal is raised after
    it); a line a crash cut is dropped; a key journaled twice counts once, the first wins; and
    `open` rewrites the file without the cut line."""
    path = tmp_path / "runs.jsonl"
    journal = _journal(path, signal_on=2)
    journal.open([{"k": 0, "x": 1.0}])
    assert journal.append({"k": 1, "x": 2.0})
    with SignalGuard():
        with pytest.raises(Terminated):
            journal.append({"k": 2, "x": 3.0})
    assert not journal.append({"k": 1, "x": -1.0})  # journaled already: nothing written
    journal.close()
    with open(path, "a", encoding="utf-8") as f:
        f.write('{"k": 1, "x": -1.0}\n{"k": 3, "x"')  # a second line of key 1, a cut line
    again = _journal(path)
    assert again.read() == [{"k": 0, "x": 1.0}, {"k": 1, "x": 2.0}, {"k": 2, "x": 3.0}]
    again.open(again.read())
    again.close()
    assert path.read_text().count("\n") == 3 and '"k": 3' not in path.read_text()
    assert _journal(tmp_path / "none.jsonl").read() == []
    assert leftovers(tmp_path) == []


def test_saved_settings_replace_an_earlier_run(tmp_path):
    """`save` removes the outputs of an earlier run (a file, a folder, one never written) and
    writes the settings, which read back equal."""
    from dataclasses import dataclass

    @dataclass(frozen=True)
    class Settings(SavedSettings):
        n: int

    (tmp_path / "old.csv").write_text("x")
    (tmp_path / "worst").mkdir()
    (tmp_path / "worst" / "a.toml").write_text("x")
    (tmp_path / "keep.txt").write_text("x")
    stale = [tmp_path / "old.csv", tmp_path / "worst", tmp_path / "never.json"]
    path = Settings(3).save(tmp_path / "config.json", stale)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["config.json", "keep.txt"]
    assert Settings.from_json(path.read_text(), str(path)) == Settings(3)


def test_interrupted_status_is_the_signal_received():
    """143 after SIGTERM under a guard, 130 after Ctrl-C or without a guard."""
    assert SignalGuard.interrupted_status() == 130
    SignalGuard.silence_active()  # no guard: nothing to do
    with SignalGuard() as guard:
        guard.silence_active()
        os.kill(os.getpid(), signal.SIGTERM)  # silenced: recorded, not raised
        time.sleep(0.05)
        assert SignalGuard.interrupted_status() == 143
    assert SignalGuard.interrupted_status() == 130


def test_saved_settings_round_trip_and_a_foreign_file_is_refused():
    """Settings read back equal those written (tuples written as JSON lists come back as
    tuples); a file that is not such settings is refused naming the file and the command."""
    from dataclasses import dataclass

    @dataclass(frozen=True)
    class Settings(SavedSettings):
        name: str
        sizes: tuple[float, ...]
        duration: float | None

        KIND = "test"

    settings = Settings("a", (0.5, 2.0), None)
    assert '"sizes": [\n  0.5,' in settings.to_json()
    assert Settings.from_json(settings.to_json(), "here.json") == settings
    for text in ("[1, 2]", '{"name": "a"}', "{", '{"name": "a", "sizes": [], "other": 1}'):
        with pytest.raises(SweepError, match="here.json is not a test configuration"):
            Settings.from_json(text, "here.json")


def test_byte_sizes():
    assert parse_bytes("2G") == 2 * 1024**3 and parse_bytes("512M") == 512 * 1024**2
    assert parse_bytes("1e9") == 10**9
    assert format_bytes(1.5 * 1024**3) == "1.5 GiB"
