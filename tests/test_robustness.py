"""No run lost or corrupted, nothing written outside --out (issue 14): concurrent runs, signals
at random instants, a full or read-only disk, hostile names. Every check reads the files back.
"""

from __future__ import annotations

import errno
import fcntl
import io
import json
import os
import re
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ftsmc_pin import outputs
from ftsmc_pin.cli import main
from ftsmc_pin.errors import MemoryBudgetError, OutputInUse
from ftsmc_pin.outputs import OutputLock
from ftsmc_pin.result import Result
from ftsmc_pin.scenario import check_memory, load_scenario

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE2 = ROOT / "examples" / "scenarios" / "paper_example2.toml"


def cli(*args: str, cwd: Path | None = None, **kw) -> subprocess.Popen:
    """``python -m ftsmc_pin.cli ARGS`` of this checkout, in a new process."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.Popen(
        [sys.executable, "-m", "ftsmc_pin.cli", *args],
        cwd=cwd or ROOT,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        **kw,
    )


def check_folder(out: Path) -> dict[str, Result]:
    """Every .npz in ``out`` loads, metrics.json (if any) is valid JSON listing exactly those
    files with the same status, and no temporary file is left. Returns the results."""
    if not out.exists():
        return {}
    names = sorted(p.name for p in out.iterdir())
    assert not [n for n in names if n.startswith(".")], names  # temp files, staging folders
    results = {p.stem: Result.load(p) for p in sorted(out.glob("*.npz"))}
    metrics_path = out / "metrics.json"
    if metrics_path.exists():
        metrics = json.loads(metrics_path.read_text())
        assert set(metrics) == set(results), (metrics.keys(), results.keys())
        for label, res in results.items():
            assert metrics[label]["status"] == res.status
    else:
        assert not results, names
    for png in out.glob("*.png"):
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 1000
    return results


#: How long the concurrent-runs test waits for the runs to reach the lock, then for the winner
#: to finish [s] (each takes about a second on an idle machine; a loaded one is far slower).
CONCURRENT_TIMEOUT_S = 300.0

#: How often the concurrent-runs test looks at the two processes and the pipe [s].
CONCURRENT_POLL_S = 0.02


def open_by(pid: int, path: Path) -> bool:
    """Whether process ``pid`` has the file ``path`` open (Linux ``/proc/PID/fd``)."""
    try:
        return any(os.readlink(fd) == str(path) for fd in Path(f"/proc/{pid}/fd").iterdir())
    except OSError:  # the process has ended, or closed a file meanwhile: look again later
        return False


def test_two_concurrent_runs_on_one_out(tmp_path):
    """Two runs started together on one --out: one writes everything, the other is refused
    with a message naming the first one's PID and touches nothing; the folder then holds one
    consistent run, the earlier run it held being removed.

    The overlap is certain, not left to the scheduler. The folder holds an earlier run whose
    metrics.json is a named pipe: the run that takes the lock reads it (to remove the results
    it lists) and waits there, holding the lock, until this test writes into the pipe, which
    it does only once the other run has ended. Without the pipe, the two runs reach the lock
    a time apart that depends on the scheduler, and on a loaded machine it can exceed the
    time a 2 s run holds the lock: both then succeed (right for two runs one after the
    other), and the lock is not tested. A run that read metrics.json before taking the lock
    would wait on the pipe too, and fail this test: that race would let a refused run delete
    the winner's files."""
    out = tmp_path / "shared"
    out.mkdir()
    earlier = out / "earlier.npz"
    earlier_bytes = b"a result of an earlier run"
    earlier.write_bytes(earlier_bytes)
    pipe = out / "metrics.json"
    os.mkfifo(pipe)
    args = ("run", "paper_example1", "--duration", "2.0", "--no-plots", "--no-html")
    procs = [cli(*args, "--out", str(out)) for _ in range(2)]
    writer: int | None = None  # the pipe's write end, open once the winner reads it
    try:
        deadline = time.monotonic() + CONCURRENT_TIMEOUT_S
        ended: list[subprocess.Popen] = []
        while not (writer is not None and ended) and len(ended) < len(procs):
            assert time.monotonic() < deadline, "no run took the lock, or none was refused"
            if writer is None:
                try:  # succeeds once a reader has the pipe open: the winner, lock held
                    writer = os.open(pipe, os.O_WRONLY | os.O_NONBLOCK)
                except OSError as exc:
                    if exc.errno != errno.ENXIO:  # ENXIO: no reader yet
                        raise
            ended = [p for p in procs if p.poll() is not None]
            readers = [p.pid for p in procs if open_by(p.pid, pipe)]
            assert len(readers) < len(procs), f"both runs read metrics.json, lock or not: {readers}"
            time.sleep(CONCURRENT_POLL_S)
        assert writer is not None and len(ended) == 1, [p.communicate() for p in ended]
        loser = ended[0]
        winner = procs[1 - procs.index(loser)]
        loser_out, loser_err = loser.communicate()
        assert loser.returncode == 2, (loser.returncode, loser_out, loser_err)
        assert f"in use by another ftsmc-pin run (process {winner.pid})" in loser_err
        assert "Traceback" not in loser_err
        assert winner.poll() is None  # the refused run began and ended while the lock was held
        # the refused run touched nothing
        assert sorted(p.name for p in out.iterdir()) == ["earlier.npz", "metrics.json"]
        assert stat.S_ISFIFO(pipe.lstat().st_mode) and earlier.read_bytes() == earlier_bytes
        os.write(writer, json.dumps({"earlier": {"status": "completed"}}).encode())
        os.close(writer)
        writer = None
        win_out, win_err = winner.communicate(timeout=CONCURRENT_TIMEOUT_S)
        assert winner.returncode == 0, (winner.returncode, win_out, win_err)
        assert "Traceback" not in win_err
    finally:
        if writer is not None:
            os.close(writer)
        for proc in procs:
            if proc.poll() is None:
                proc.kill()
                proc.communicate()
    assert not earlier.exists()  # removed by the winner, as metrics.json listed it
    results = check_folder(out)
    assert len(results) == 7  # 4 controllers + the 3 initial conditions of the first
    assert all(r.status == "completed" for r in results.values())


def test_a_lock_released_while_being_refused_is_taken(tmp_path, monkeypatch):
    """The holder releases the lock between a refused ``flock`` and the look-up of its PID in
    /proc/locks: the folder is free by then, so the lock is taken (it was refused, naming no
    process). The release is injected at that instant, so the race is hit every time."""
    holder = OutputLock(tmp_path).acquire()
    real_flock = fcntl.flock
    refused = []

    def flock_then_holder_ends(fd: int, operation: int) -> None:
        try:
            real_flock(fd, operation)
        except BlockingIOError:
            refused.append(fd)
            holder.release()  # the holder ends right after refusing this attempt
            raise

    monkeypatch.setattr(fcntl, "flock", flock_then_holder_ends)
    lock = OutputLock(tmp_path).acquire()
    monkeypatch.undo()
    try:
        assert len(refused) == 1  # the first attempt was refused: the race was hit
        with pytest.raises(OutputInUse) as info:  # and the folder is now this lock's
            OutputLock(tmp_path).acquire()
        assert info.value.pid == os.getpid()
    finally:
        lock.release()


def test_a_holder_shown_as_process_0_is_not_named(tmp_path, monkeypatch):
    """/proc/locks shows PID 0 for a holder that has ended (its forked workers still hold the
    lock) or that another PID namespace hides: the refusal names no process, not 'process 0'.
    The file is replaced by one holding only that line, for the folder's inode."""
    st = os.stat(tmp_path)
    key = f"{os.major(st.st_dev):02x}:{os.minor(st.st_dev):02x}:{st.st_ino}"
    locks = f"1: FLOCK  ADVISORY  WRITE 0 {key} 0 EOF\n"
    real_open = open

    def open_with_locks(file, *args, **kwargs):
        if file == "/proc/locks":
            return io.StringIO(locks)
        return real_open(file, *args, **kwargs)

    with OutputLock(tmp_path):
        monkeypatch.setattr(outputs, "open", open_with_locks, raising=False)
        with pytest.raises(OutputInUse, match=r"\(another process\)") as info:
            OutputLock(tmp_path).acquire()
    assert info.value.pid is None


@pytest.mark.slow  # subprocess runs, interrupted
def test_signals_at_20_random_instants_keep_every_result_loadable(tmp_path):
    """SIGINT / SIGTERM at 20 random instants of a run (before, during and after the writes):
    exit status 130 / 143 (0 if it had ended), no traceback, every .npz loads, metrics.json
    matches the .npz files, and the run cut mid-way is saved as 'interrupted'."""
    helper = Path(__file__).with_name("_signal_stress.py")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.run(
        [sys.executable, str(helper), str(tmp_path), "20", "14"],
        capture_output=True,
        text=True,
        env=env,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    lines = [json.loads(line) for line in proc.stdout.splitlines() if line.startswith("{")]
    children = [line for line in lines if "index" in line]
    assert len(children) == 20
    seen = {"interrupted": 0, "completed_before": 0, "nothing": 0}
    for child in children:
        out = tmp_path / str(child["index"])
        code = child["code"]
        stderr = Path(f"{out}.stderr").read_text()
        assert "Traceback" not in stderr, stderr
        expected = 128 + child["signal"]
        results = check_folder(out)
        if code in (-child["signal"], 70):  # before main() installed its handlers (a few ms)
            assert not out.exists(), child
            seen["nothing"] += 1
            continue
        assert code in (0, expected), (child, stderr)
        if code == expected and results:
            statuses = [r.status for r in results.values()]
            # finished runs completed; at most the last one interrupted
            assert statuses.count("interrupted") <= 1
            if "interrupted" in statuses:
                seen["interrupted"] += 1
                cut = next(r for r in results.values() if r.status == "interrupted")
                assert cut.n_samples < 10_001
        elif code == expected:
            seen["nothing"] += 1
        if code == 0:
            assert len(results) == 2 and all(r.completed for r in results.values())
        if results and any(r.status == "completed" for r in results.values()):
            seen["completed_before"] += 1
    print("signal stress:", seen, lines[-1])
    assert seen["interrupted"] >= 2  # the random instants did hit the simulations


@pytest.mark.slow  # subprocess runs, interrupted
def test_sigterm_saves_the_running_controller_with_its_samples(tmp_path):
    """A real `ftsmc-pin run` sent SIGTERM mid-run: exit 143, no traceback, the finished
    controllers are complete, the running one is 'interrupted' with the samples it had."""
    out = tmp_path / "term"
    # Example 2 for 100 s: each controller runs for about a second (100 000 periods), so the
    # signal sent 0.3 s after the first one is written finds the second one running.
    proc = cli("run", "paper_example2", "--duration", "100", "--no-plots", "--no-html",
               "--out", str(out))  # fmt: skip
    deadline = time.monotonic() + 120
    while not (out / "metrics.json").exists() and time.monotonic() < deadline:
        time.sleep(0.05)  # the first controller is written: the second one is running
    time.sleep(0.3)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 143, err
    assert "Traceback" not in err and "terminated (SIGTERM)" in err
    results = check_folder(out)
    statuses = [r.status for r in results.values()]
    assert statuses.count("interrupted") == 1 and "completed" in statuses
    cut = next(r for r in results.values() if r.status == "interrupted")
    assert 0 < cut.n_samples < 100_001


@pytest.mark.slow  # subprocess runs, interrupted
def test_sigint_during_a_sweep_keeps_each_finished_run_and_resume_is_identical(tmp_path):
    """Ctrl-C (SIGINT to the whole process group, as a terminal sends it) during a sweep:
    exit 130, the partial sweep.csv and summary.json are written from the finished runs, and
    --resume gives the same sweep.csv as an uninterrupted sweep."""
    # 100 s of the pendulum: each run takes about 0.1–0.2 s of a worker (at 0.5 s a fast
    # machine finished all 12 runs between the second journal line and the signal)
    common = ("--n", "6", "--duration", "100", "--controller", "ftsmc", "--controller",
              "li_cai", "--workers", "2")  # fmt: skip
    full = tmp_path / "full"
    ref = cli("sweep", "paper_example1", *common, "--out", str(full))
    ref.communicate(timeout=300)
    assert ref.returncode == 0
    cut = tmp_path / "cut"
    proc = cli("sweep", "paper_example1", *common, "--out", str(cut), start_new_session=True)
    deadline = time.monotonic() + 120
    journal = cut / "runs.jsonl"
    while time.monotonic() < deadline and not (
        journal.exists() and journal.read_text().count("\n") >= 2
    ):
        time.sleep(0.02)
    os.killpg(proc.pid, signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, (out, err)
    assert "Traceback" not in err
    summary = json.loads((cut / "summary.json").read_text())
    assert summary["complete"] is False and 2 <= summary["runs_done"] < 12
    rows = (cut / "sweep.csv").read_text().splitlines()
    assert len(rows) == 1 + summary["runs_done"]
    resumed = cli("sweep", "--resume", str(cut), "--workers", "2")
    out, err = resumed.communicate(timeout=300)
    assert resumed.returncode == 0, err
    assert "resuming" in out
    assert (cut / "sweep.csv").read_text() == (full / "sweep.csv").read_text()
    assert json.loads((cut / "summary.json").read_text())["complete"] is True


def _mount_tmpfs(where: Path, options: str) -> None:
    where.mkdir()
    res = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(where)], capture_output=True
    )
    if res.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs: {res.stderr.decode().strip()}")


@pytest.fixture
def small_disk(tmp_path):
    """A 192 KiB tmpfs (root only)."""
    if os.geteuid() != 0:
        pytest.skip("mounting a small tmpfs needs root")
    disk = tmp_path / "disk"
    _mount_tmpfs(disk, "size=192k")
    yield disk
    subprocess.run(["umount", "-l", str(disk)], check=False)


@pytest.fixture
def read_only_disk(tmp_path):
    if os.geteuid() != 0:
        pytest.skip("mounting a read-only tmpfs needs root")
    disk = tmp_path / "ro"
    _mount_tmpfs(disk, "size=64k,ro")
    yield disk
    subprocess.run(["umount", "-l", str(disk)], check=False)


@pytest.mark.parametrize(
    "args",
    [["--duration", "2.0", "--no-plots"], ["--duration", "0.2"]],
    ids=["npz-does-not-fit", "figures-do-not-fit"],
)
def test_full_disk_gives_a_one_line_error_and_no_partial_file(small_disk, capsys, args):
    """A result (or the figures) that does not fit: exit 2, one line naming the fix, no
    partial file left; what was written before still loads."""
    out = small_disk / "run"
    code = main(["run", *args, "--no-html", "--out", str(out)])
    err = [line for line in capsys.readouterr().err.splitlines() if "[" not in line]  # no bars
    assert code == 2
    assert len(err) == 1 and "the disk is full" in err[0] and "--out" in err[0], err
    results = check_folder(out)
    if "--no-plots" not in args:  # the results were written before the figures failed
        assert set(results) == {"ftsmc", "boukattaya"}


def test_a_run_interrupted_before_its_first_sample(tmp_path, monkeypatch):
    """Ctrl-C before the first sample used to end in 'ValueError: the result holds no sample'
    and no metrics.json: now the empty result is saved with a metrics stub, no figure."""
    import ftsmc_pin.runner as runner
    from ftsmc_pin.scenario import prepare

    real = runner.run_prepared

    def cut_at_zero(prep, name, **kw):
        res = real(prep, name, **kw)
        empty = {f: getattr(res, f)[:0] for f in ("t", "q", "v", "q_des", "v_des", "a_des",
                 "tau", "tau_cmd", "tau_d", "a", "s", "d_hat", "d_true", "obs_error")}  # fmt: skip
        return Result(**empty, controller=name, status="interrupted", message="at t = 0")

    monkeypatch.setattr(runner, "run_prepared", cut_at_zero)
    prep = prepare(load_scenario("paper_example2"), duration=0.05)
    run = runner.run_and_write(prep, tmp_path / "o", progress=False)
    assert run.interrupted and list(run.results) == ["ftsmc"]
    results = check_folder(tmp_path / "o")
    assert results["ftsmc"].n_samples == 0
    assert json.loads((tmp_path / "o" / "metrics.json").read_text())["ftsmc"]["samples"] == 0


def test_read_only_folder_is_a_clear_error(read_only_disk, capsys):
    code = main(["run", "--duration", "0.1", "--no-plots", "--no-html",
                 "--out", str(read_only_disk / "x")])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 2 and "not writable" in err and "Traceback" not in err
    code = main(["run", "--duration", "0.1", "--no-plots", "--no-html",
                 "--out", str(read_only_disk)])  # fmt: skip
    assert code == 2 and "not writable" in capsys.readouterr().err


def _scenario(tmp_path: Path, **replace: str) -> Path:
    text = EXAMPLE2.read_text()
    for old, new in replace.items():
        assert old in text, old
        text = text.replace(old, new, 1)
    path = tmp_path / "hostile" / "s.toml"
    path.parent.mkdir(exist_ok=True)
    path.write_text(text)
    return path


def _tree(folder: Path) -> set[str]:
    return {str(p.relative_to(folder)) for p in folder.rglob("*")}


@pytest.mark.parametrize(
    "replace",
    [
        {'type = "ftsmc"': 'type = "ftsmc"\nname = "../escaped"'},
        {'type = "ftsmc"': 'type = "ftsmc"\nname = "a/b"'},
        {'name = "paper_example2"': 'name = "/tmp/ftsmc-absolute-escape"'},
        {'name = "paper_example2"': 'name = "../../up"'},
    ],
    ids=["dotdot-controller", "slash-controller", "absolute-scenario", "dotdot-scenario"],
)
def test_scenario_names_cannot_write_outside_out(tmp_path, monkeypatch, capsys, replace):
    """A hostile name is refused before anything is written, anywhere (with and without
    --out: the default output folder is built from the scenario name)."""
    path = _scenario(tmp_path, **replace)
    monkeypatch.chdir(tmp_path)
    before = _tree(tmp_path)
    for extra in (["--out", str(tmp_path / "out")], []):
        code = main(["run", str(path), "--duration", "0.1", "--no-plots", "--no-html", *extra])
        err = capsys.readouterr().err
        assert code == 2 and "cannot be used as a file name" in err, err
    assert _tree(tmp_path) == before
    assert not Path("/tmp/ftsmc-absolute-escape").exists()
    assert not (tmp_path.parent / "escaped.npz").exists()


def test_out_naming_a_file_and_empty_out(tmp_path, capsys):
    (tmp_path / "file").write_text("keep me")
    assert main(["run", "--duration", "0.1", "--out", str(tmp_path / "file")]) == 2
    assert "existing file, not a folder" in capsys.readouterr().err
    assert (tmp_path / "file").read_text() == "keep me"
    assert main(["run", "--duration", "0.1", "--out", ""]) == 2
    assert "--out is empty" in capsys.readouterr().err


def test_a_second_run_into_the_same_folder_replaces_the_first(tmp_path):
    """Sequential runs into one folder never mix: the earlier run's results are removed."""
    out = tmp_path / "o"
    assert main(["run", "--duration", "0.2", "--no-plots", "--no-html", "--out", str(out)]) == 0
    assert main(["run", "--controller", "computed_torque", "--duration", "0.2", "--no-plots",
                 "--no-html", "--out", str(out)]) == 0  # fmt: skip
    assert set(check_folder(out)) == {"computed_torque"}


def test_lock_held_elsewhere_refuses_the_run(tmp_path, capsys):
    out = tmp_path / "busy"
    out.mkdir()
    with OutputLock(out):
        code = main(["run", "--duration", "0.1", "--no-plots", "--no-html", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and f"(process {os.getpid()})" in err
    assert list(out.iterdir()) == []


def test_memory_is_refused_upfront_with_the_fix(tmp_path, monkeypatch, capsys):
    """duration = 1e9 s and (under an 8 GiB budget) 1e5 s: a one-line error naming a
    log_every that fits, at once, before anything is allocated or written."""
    out = tmp_path / "big"
    start = time.perf_counter()
    assert main(["run", "--duration", "1e9", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "log_every = " in err and "--log-every" in err, err
    monkeypatch.setenv("FTSMC_PIN_MEMORY_BUDGET", "8G")
    assert main(["run", "--duration", "1e5", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    k = int(re.search(r"log_every = (\d+)", err).group(1))
    assert time.perf_counter() - start < 30 and not out.exists()
    sc = load_scenario("paper_example2").with_duration(1e5)
    check_memory(sc.options, 2, log_every=k, budget=8 * 1024**3)  # the suggested k fits
    with pytest.raises(MemoryBudgetError, match="log_every"):
        check_memory(sc.options, 2, log_every=k // 2, budget=8 * 1024**3)


def _log_every_supported() -> bool:
    from ftsmc_pin.simulate import SimulationOptions

    return "log_every" in SimulationOptions.__dataclass_fields__


def _peak_rss(args: list[str], tmp_path: Path) -> tuple[int, int]:
    """Peak resident memory [bytes] of ``ftsmc-pin ARGS`` in a subprocess, and its status."""
    code = (
        "import resource, sys\nfrom ftsmc_pin.cli import main\ncode = main(sys.argv[1:])\n"
        "print('maxrss', resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)\nsys.exit(code)\n"
    )
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    res = subprocess.run(
        [sys.executable, "-c", code, *args], capture_output=True, text=True, env=env, cwd=tmp_path
    )
    match = re.search(r"maxrss (\d+)", res.stdout)
    assert match, res.stderr[-2000:]
    return int(match.group(1)) * 1024, res.returncode


@pytest.mark.skipif(not _log_every_supported(), reason="SimulationOptions has no log_every yet")
def test_log_every_records_every_kth_period(tmp_path):
    """--log-every 10: 1 s at 1 ms gives 101 samples, every 10 ms."""
    out = tmp_path / "k"
    code = main(["run", "--duration", "1.0", "--log-every", "10", "--no-plots", "--no-html",
                 "--controller", "ftsmc", "--out", str(out)])  # fmt: skip
    assert code == 0
    res = Result.load(out / "ftsmc.npz")
    assert res.n_samples == 101 and abs(res.t[1] - res.t[0] - 0.01) < 1e-12


@pytest.mark.skipif(not _log_every_supported(), reason="SimulationOptions has no log_every yet")
@pytest.mark.skipif(
    os.environ.get("FTSMC_PIN_SLOW_TESTS") != "1",
    reason="a 1e5 s run (1e8 periods) takes tens of minutes; set FTSMC_PIN_SLOW_TESTS=1",
)
def test_a_1e5_s_run_with_log_every_stays_under_1_gib(tmp_path):
    """The issue's long run: 1e5 s at 1 ms (1e8 periods) with log_every = 1000."""
    rss, code = _peak_rss(["run", "--duration", "1e5", "--log-every", "1000", "--controller",
                           "ftsmc", "--no-plots", "--no-html", "--out", str(tmp_path / "o")],
                          tmp_path)  # fmt: skip
    assert code == 0 and rss < 1024**3, rss


@pytest.mark.skipif(not _log_every_supported(), reason="SimulationOptions has no log_every yet")
def test_memory_of_a_long_run_does_not_grow_with_log_every(tmp_path):
    """CI-sized version of the 1e5 s run (~15 s): 300 s (3e5 periods) with log_every = 1000
    peaks within 32 MiB of a 1 s run, while its full log alone would be 65 MiB (3e5 samples
    × 216 B), so a run that kept every period fails this."""
    base, code = _peak_rss(["run", "--duration", "1", "--controller", "ftsmc", "--no-plots",
                            "--no-html", "--out", str(tmp_path / "a")], tmp_path)  # fmt: skip
    assert code == 0
    long, code = _peak_rss(["run", "--duration", "300", "--log-every", "1000", "--controller",
                            "ftsmc", "--no-plots", "--no-html", "--out", str(tmp_path / "b")],
                           tmp_path)  # fmt: skip
    assert code == 0 and long - base < 32 * 1024**2, (base, long)
    assert Result.load(tmp_path / "b" / "ftsmc.npz").n_samples == 301
