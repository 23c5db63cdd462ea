"""What a newcomer sees: progress on a terminal, strict JSON files, a clean repository."""

from __future__ import annotations

import json
import os
import pty
import re
import select
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from ftsmc_pin.errors import RobotNotFound
from ftsmc_pin.progress import Reporter
from ftsmc_pin.robot import load_robot

REPO = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": str(REPO), "COLUMNS": "120", "LINES": "40"}


def _reject(name: str) -> None:
    raise ValueError(f"non-standard JSON constant {name}")


def _in_pty(args: list[str], cwd: Path, timeout: float = 240.0) -> str:
    """Run ``python args`` with stdout and stderr on a pseudo-terminal; return what it wrote."""
    leader, follower = pty.openpty()
    proc = subprocess.Popen(
        [sys.executable, *args], stdin=follower, stdout=follower, stderr=follower, cwd=cwd, env=ENV
    )
    os.close(follower)
    chunks: list[bytes] = []
    end = time.monotonic() + timeout
    try:
        while time.monotonic() < end:
            ready, _, _ = select.select([leader], [], [], 1.0)
            if ready:
                try:
                    data = os.read(leader, 65536)
                except OSError:  # the child closed the terminal
                    break
                if not data:
                    break
                chunks.append(data)
            elif proc.poll() is not None:
                break
        else:
            proc.kill()
            pytest.fail(f"{args} did not end within {timeout} s")
    finally:
        proc.wait(timeout=30)
        os.close(leader)
    assert proc.returncode == 0, b"".join(chunks).decode(errors="replace")
    return b"".join(chunks).decode(errors="replace")


def _sweep_args(out: Path, *extra: str) -> list[str]:
    return [
        "-m",
        "ftsmc_pin.cli",
        "sweep",
        "paper_example1",
        "--controller",
        "ftsmc",
        "--n",
        "4",
        "--duration",
        "0.3",
        "--workers",
        "1",
        "--out",
        str(out),
        *extra,
    ]


def test_sweep_on_a_terminal_shows_runs_done_and_an_eta_before_it_ends(tmp_path: Path) -> None:
    """Read through a pseudo-terminal: frames "k/4 runs ... ETA mm:ss" with k < 4 come before
    the summary, then the files being written; every JSON file written is strict JSON."""
    text = _in_pty(_sweep_args(tmp_path / "sweep"), REPO)
    frames = re.findall(r"(\d)/4 runs .*?ETA (\d\d:\d\d)", text)
    assert any(int(k) < 4 for k, _ in frames), text
    first_partial = min(text.index(f"{k}/4 runs") for k, _ in frames if int(k) < 4)
    assert first_partial < text.index("converged")
    assert "diverged 0, not settled" in text
    assert "writing sweep_settling_time.png" in text
    files = sorted((tmp_path / "sweep").glob("*.json"))
    assert {p.name for p in files} == {"sweep.json", "summary.json", "sweep-config.json"}
    for path in files:
        json.loads(path.read_text(), parse_constant=_reject)


def test_sweep_quiet_or_piped_prints_no_bar(tmp_path: Path) -> None:
    """--quiet on a terminal, and any output that is not a terminal, show no bar."""
    quiet = _in_pty(_sweep_args(tmp_path / "q", "--quiet"), REPO)
    assert "ETA" not in quiet and "converged" in quiet
    piped = subprocess.run(
        [sys.executable, *_sweep_args(tmp_path / "p")],
        capture_output=True,
        text=True,
        cwd=REPO,
        env=ENV,
        check=True,
    )
    assert "ETA" not in piped.stdout + piped.stderr and "converged" in piped.stdout


def test_run_bar_reports_elapsed_eta_and_rate() -> None:
    """A run's bar, fed by simulate()'s (k, n) callback, shows percentage, elapsed, ETA and
    the rate in steps per second; a disabled reporter writes nothing."""
    import io

    stream = io.StringIO()
    bar = Reporter(stream=stream, enabled=True).run_bar("ftsmc")
    for k in range(0, 1001, 200):
        bar(k, 1000)
    bar.close()
    text = stream.getvalue()
    assert "ftsmc" in text and "100%" in text and "elapsed 00:00" in text
    assert re.search(r"ETA \d\d:\d\d", text) and "step/s" in text
    silent = io.StringIO()
    quiet = Reporter(stream=silent, quiet=True)
    quiet.run_bar("x")(5, 10)
    with quiet.writing("figures"):
        pass
    assert silent.getvalue() == "" and not quiet.enabled


def test_run_bar_draws_one_bar_even_when_called_again_at_the_end() -> None:
    """The loop may report the last step twice (the end of the run, then its result): the
    second call must not draw a second, instant 0→100 % bar."""
    import io

    stream = io.StringIO()
    bar = Reporter(stream=stream, enabled=True).run_bar("ftsmc")
    for k in (0, 500, 1000, 1000):
        bar(k, 1000)
    bar.close()
    assert len(re.findall(r"\s0%\|", stream.getvalue())) == 1, stream.getvalue()


def test_every_json_a_run_writes_is_strict(tmp_path: Path) -> None:
    """metrics.json and the .npz headers hold null, never NaN, even for a run that diverges."""
    from ftsmc_pin.result import Result
    from ftsmc_pin.runner import run_and_write
    from ftsmc_pin.scenario import load_scenario, prepare

    prep = prepare(load_scenario("paper_example1"), controllers=["yang_yang"], duration=0.3)
    run = run_and_write(prep, tmp_path, plots=False, html=False, progress=False)
    metrics = json.loads((tmp_path / "metrics.json").read_text(), parse_constant=_reject)
    assert metrics["yang_yang"]["observer_convergence_time_s"] is None
    for path in tmp_path.glob("*.npz"):
        with np.load(path, allow_pickle=False) as data:
            json.loads(str(data["header"]), parse_constant=_reject)
        assert Result.load(path).controller == "yang_yang"
    assert [p.suffix for p in run.files].count(".json") == 1


def test_unknown_robot_lists_fixed_base_names_only() -> None:
    """The error lists names that can load (two_link_arm, ur5, panda), no floating base."""
    with pytest.raises(RobotNotFound) as info:
        load_robot("no_such_robot")
    names = set(info.value.available)
    assert {"two_link_arm", "ur5", "panda"} <= names
    assert not names & {"anymal", "talos", "go1", "solo12", "romeo", "hyq"}


def _git(*args: str) -> str:
    return subprocess.run(
        ["git", *args], cwd=REPO, capture_output=True, text=True, check=True
    ).stdout


needs_git = pytest.mark.skipif(
    shutil.which("git") is None or not (REPO / ".git").exists(), reason="not a git checkout"
)


@needs_git
def test_no_tracked_file_refers_outside_the_repository() -> None:
    """Nothing tracked points at the shared folder beside the repository (the paper notes
    live in docs/paper-notes.md), and no build product (egg-info) is tracked."""
    hits = subprocess.run(
        ["git", "grep", "-n", "-I", "-F", "-e", "../" + "shared"],
        cwd=REPO,
        capture_output=True,
        text=True,
    )
    assert hits.returncode == 1, hits.stdout  # 1: no match
    assert not [p for p in _git("ls-files").splitlines() if ".egg-info" in p]
    assert (REPO / "docs" / "paper-notes.md").is_file()


@needs_git
def test_quick_start_leaves_git_status_clean() -> None:
    """What the Quick start creates (egg-info, runs/, a venv, caches) is ignored, and a run
    from the repository root changes no tracked file."""
    ignored = ["ftsmc_pin.egg-info/PKG-INFO", "runs/x/metrics.json", ".venv/bin/python"]
    out = subprocess.run(
        ["git", "check-ignore", "--no-index", *ignored], cwd=REPO, capture_output=True, text=True
    )
    assert out.stdout.split() == ignored
    before = _git("status", "--porcelain")
    target = REPO / "runs" / "test-quick-start"
    try:
        subprocess.run(
            [
                sys.executable,
                *("-m", "ftsmc_pin.cli", "run", "--duration", "0.05", "--no-html", "--no-plots"),
                *("--out", str(target.relative_to(REPO))),
            ],
            cwd=REPO,
            env=ENV,
            capture_output=True,
            check=True,
        )
        assert (target / "metrics.json").is_file()
        assert _git("status", "--porcelain") == before
    finally:
        shutil.rmtree(target, ignore_errors=True)
