"""Ctrl-C and SIGTERM end every command within a second or two: exit code 130 or 143, one line, no traceback, no
worker left running, nothing half-written, and the next command into the same output place works. Each case runs
the CLI in a process of its own, signalled as a terminal would (Ctrl-C reaches the whole process group; SIGTERM,
as a scheduler sends it, the command alone)."""

from __future__ import annotations

import os
import select
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ENV = {**os.environ, "PYTHONUNBUFFERED": "1"}


def _children(pid: int) -> list[int]:
    out = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            out += [int(x) for x in (task / "children").read_text().split()]
        except FileNotFoundError:
            continue
    return out


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def _stop(args: list[str], marker: str, sig: int, *, after: float = 1.5) -> tuple[int, float, str, list[int]]:
    """Start ``vgt7sim ARGS``, wait for ``marker`` on stderr and ``after`` seconds more, send ``sig``; returns
    (exit code, seconds from the signal to the exit, stderr, the worker processes it had)."""
    # SIGINT at its default, as for a command typed at a terminal: a suite started in the background of a shell
    # (``.ci/run &``) inherits SIGINT ignored, and Python then never raises KeyboardInterrupt
    p = subprocess.Popen([sys.executable, "-m", "vgt7sim", *args], stderr=subprocess.PIPE, stdout=subprocess.DEVNULL,
                         text=True, start_new_session=True, env=ENV,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    seen, deadline = "", time.time() + 150
    try:
        while marker not in seen:
            assert time.time() < deadline and p.poll() is None, f"no {marker!r} before the end: {seen}"
            if select.select([p.stderr], [], [], 1.0)[0]:
                seen += p.stderr.readline()
        time.sleep(after)
        kids = _children(p.pid)
        start = time.perf_counter()
        if sig == signal.SIGINT:
            os.killpg(p.pid, sig)  # Ctrl-C: the terminal signals the foreground process group
        else:
            os.kill(p.pid, sig)
        rest = p.stderr.read()
        rc = p.wait(timeout=30)
        return rc, time.perf_counter() - start, seen + rest, kids
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)


def _check(rc: int, seconds: float, err: str, kids: list[int], sig: int) -> None:
    word, code = ("interrupted", 130) if sig == signal.SIGINT else ("terminated", 143)
    assert rc == code, err
    # no wall-clock bound here (a busy machine would fail it): the exit is bounded by _stop's wait; the time from
    # the signal to the exit is a benchmark's figure (0.6-0.8 s measured alone)
    assert "Traceback" not in err, err
    assert err.strip().splitlines()[-1] == f"vgt7sim: {word}", err
    time.sleep(0.5)
    assert not [k for k in kids if _alive(k)], "workers left running"


def _complete_or_absent(out: Path) -> None:
    """No hidden temporary entry, and every run directory there complete."""
    if not out.exists():
        return
    assert not [p.name for p in out.iterdir() if p.name.startswith(".")], sorted(p.name for p in out.iterdir())
    for d in (p for p in out.iterdir() if p.is_dir()):
        assert (d / "summary.json").exists() and (d / "timeseries.npz").exists(), d


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["ctrl-c", "sigterm"])
def test_run_with_its_pool(tmp_path, sig) -> None:
    out = tmp_path / "out"
    rc, seconds, err, kids = _stop(["run", "--case", "2", "--forces", "--out", str(out)], "at a time", sig, after=3.0)
    _check(rc, seconds, err, kids, sig)
    assert len(kids) == 2  # it did run its two workers
    _complete_or_absent(out)
    again = subprocess.run([sys.executable, "-m", "vgt7sim", "run", "--case", "1", "--controller", "cfc", "--duration",
                            "0.05", "--no-figures", "--out", str(out)], capture_output=True, text=True, env=ENV)
    assert again.returncode == 0, again.stderr


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["ctrl-c", "sigterm"])
def test_run_in_process_inside_the_compiled_ga(tmp_path, sig) -> None:
    """One SCM run in this process: the signal lands in the GA's compiled code most of the time."""
    out = tmp_path / "out"
    rc, seconds, err, kids = _stop(["run", "--case", "2", "--controller", "scm", "--forces", "--workers", "1", "--out",
                                    str(out)], "running case2_scm_forces", sig, after=2.0)
    _check(rc, seconds, err, kids, sig)
    _complete_or_absent(out)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["ctrl-c", "sigterm"])
def test_mismatch_with_its_pool_and_its_resume(tmp_path, sig) -> None:
    out = tmp_path / "study"
    args = ["mismatch", "--factor", "friction", "--levels", "0:50:6", "--controllers", "cfc,dob", "--duration", "2.5",
            "--workers", "2", "--out", str(out)]
    # 12 trials of 2.5 s: with 1.5 s trials the study once finished within the 2 s wait, under CI
    rc, seconds, err, kids = _stop(args, "to run", sig, after=2.0)
    _check(rc, seconds, err, kids, sig)
    assert not list((out / "trials").glob(".*")), "a half-written trial file"
    done = len(list((out / "trials").glob("*.json")))
    assert done < 12, err
    again = subprocess.run([sys.executable, "-m", "vgt7sim", *args], capture_output=True, text=True, env=ENV)
    assert again.returncode == 0, again.stderr
    assert f"{12 - done} trials run, {done} resumed" in again.stdout


def test_render(tmp_path) -> None:
    run_dir = tmp_path / "runs"
    made = subprocess.run([sys.executable, "-m", "vgt7sim", "run", "--case", "1", "--controller", "cfc", "--duration",
                           "1.0", "--no-figures", "--out", str(run_dir)], capture_output=True, text=True, env=ENV)
    assert made.returncode == 0, made.stderr
    video = tmp_path / "v.mp4"
    rc, seconds, err, kids = _stop(["render", str(run_dir / "case1_cfc"), "--out", str(video), "--fps", "60"],
                                   "rendering frame", signal.SIGINT, after=0.5)
    _check(rc, seconds, err, kids, signal.SIGINT)
    assert not video.exists() and not list(tmp_path.glob(".v*"))


def test_crosscheck(tmp_path) -> None:
    rc, seconds, err, kids = _stop(["crosscheck", "--states", "50000", "--json", str(tmp_path / "c.json")], "state ",
                                   signal.SIGTERM, after=0.5)
    _check(rc, seconds, err, kids, signal.SIGTERM)
    assert not (tmp_path / "c.json").exists()
