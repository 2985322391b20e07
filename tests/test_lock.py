"""One run per folder (``samuel.run.lock``): a second writer is one line and exit 2."""

from __future__ import annotations

import errno
import os
import subprocess
import sys
import textwrap
import threading

import pytest

from samuel.cli import main
from samuel.errors import SamuelError
from samuel.run import lock
from samuel.run.lock import LOCK_NAME, hold_run

pytestmark = pytest.mark.skipif(lock.fcntl is None, reason="no flock: runs go unlocked")

TRAIN = ["--generations", "1", "--population", "4", "--episodes", "2", "--workers", "1",
         "--quiet"]


def _holder(folder) -> subprocess.Popen:
    """Another process holding ``folder``'s lock until its stdin closes."""
    code = textwrap.dedent(f"""
        import sys
        from samuel.run.lock import hold_run
        with hold_run({str(folder)!r}):
            print("held", flush=True)
            sys.stdin.read()
    """)
    proc = subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "held"
    return proc


def test_a_folder_another_run_holds_is_refused(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["train", "reach", "--out", str(out), *TRAIN]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    proc = _holder(out)
    try:
        for argv in (["train", "reach", "--out", str(out), *TRAIN],
                     ["train", "--resume", str(out), "--generations", "3", "--quiet"]):
            capsys.readouterr()
            assert main(argv) == 2
            err = capsys.readouterr().err.strip()
            assert len(err.splitlines()) == 1 and "in use by another samuel run" in err, err
        with pytest.raises(SamuelError, match="in use"), hold_run(out):
            pass
        assert {p.name: p.read_bytes() for p in out.iterdir()} == before  # untouched
    finally:
        proc.stdin.close()
        proc.wait(timeout=30)
    assert main(["train", "--resume", str(out), "--generations", "2", "--quiet"]) == 0


def test_a_killed_holder_leaves_the_folder_free(tmp_path):
    proc = _holder(tmp_path)
    proc.kill()
    proc.wait(timeout=30)
    proc.stdin.close()
    with hold_run(tmp_path):
        assert (tmp_path / LOCK_NAME).exists()


def test_the_lock_is_reentrant_within_a_thread_and_refuses_another(tmp_path):
    (tmp_path / "link").symlink_to(tmp_path, target_is_directory=True)
    with hold_run(tmp_path), hold_run(tmp_path / "."), hold_run(tmp_path / "link"):
        seen = []

        def other() -> None:
            try:
                with hold_run(tmp_path):
                    seen.append("entered")
            except SamuelError as e:
                seen.append(str(e))

        t = threading.Thread(target=other)
        t.start()
        t.join()
        assert len(seen) == 1 and "in use by another samuel run" in seen[0]
    with hold_run(tmp_path):  # released: taken again
        pass
    assert lock._held == {}


def test_resume_of_a_run_still_in_generation_0_says_it_is_held(tmp_path, capsys):
    """A live run has its lock and no checkpoint until generation 0 ends: --resume says
    it is in use, not that it stopped (and not to start it again)."""
    out = tmp_path / "run"
    out.mkdir()
    (out / "config.toml").write_text("domain = 'reach'\n")
    (out / "log.csv").write_text("generation\n")
    proc = _holder(out)
    try:
        assert main(["train", "--resume", str(out), "--quiet"]) == 2
        err = capsys.readouterr().err
        assert "in use by another samuel run" in err and "stopped" not in err, err
    finally:
        proc.stdin.close()
        proc.wait(timeout=30)
    assert main(["train", "--resume", str(out), "--quiet"]) == 2  # now: it stopped
    assert "stopped during generation 0" in capsys.readouterr().err


def test_resume_of_a_folder_without_a_run_creates_nothing(tmp_path, capsys):
    gone = tmp_path / "none"
    assert main(["train", "--resume", str(gone), "--quiet"]) == 2
    assert not gone.exists()
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["train", "--resume", str(empty), "--quiet"]) == 2
    assert list(empty.iterdir()) == []


def test_a_file_system_that_cannot_lock_runs_unlocked(tmp_path, monkeypatch):
    def flock(fd, op):
        raise OSError(errno.ENOLCK, os.strerror(errno.ENOLCK))

    monkeypatch.setattr(lock.fcntl, "flock", flock)
    with hold_run(tmp_path):
        assert (tmp_path / LOCK_NAME).exists()


def test_training_into_a_run_folder_needs_replace_and_says_what_it_replaces(tmp_path,
                                                                            capsys):
    out = tmp_path / "run"
    flags = [f for f in TRAIN if f != "--quiet"]
    assert main(["train", "reach", "--out", str(out), *flags]) == 0
    assert "replacing" not in capsys.readouterr().err
    assert main(["train", "reach", "--out", str(out), *flags]) == 2
    assert f"{out} holds a run (finished: generations 0 .. 1)" in capsys.readouterr().err
    assert main(["train", "reach", "--out", str(out), "--replace", *flags]) == 0
    err = capsys.readouterr().err
    assert f"replacing the run in {out} (--replace)" in err and "stay, of the old" not in err
    (out / "learning_curve.png").write_bytes(b"png")  # what plot and prune left there
    (out / "best_pruned.plan").write_text("")
    assert main(["train", "reach", "--out", str(out), "--replace", *flags]) == 0
    assert "(--replace); best_pruned.plan, learning_curve.png stay, of the old run" in \
        capsys.readouterr().err


def test_an_unfinished_run_is_refused_naming_how_far_it_got(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["train", "reach", "--out", str(out), *TRAIN]) == 0
    lines = (out / "log.csv").read_text().splitlines()
    (out / "log.csv").write_text("\n".join(lines[:2]) + "\n")  # as if stopped after gen 0
    assert main(["train", "reach", "--out", str(out), *TRAIN]) == 2
    assert f"{out} holds a run (generation 0 done, of 0 .. 1): samuel train --resume " \
        f"{out} continues it" in capsys.readouterr().err


def test_a_replacing_run_stopped_at_once_leaves_none_of_the_old_runs_files(tmp_path,
                                                                            monkeypatch):
    """The old run's files go before the new run writes: a stop in the new run's
    generation 0 leaves no mix of two runs (the old checkpoint with the new config)."""
    from samuel.run import train as train_module

    out = tmp_path / "run"
    assert main(["train", "reach", "--out", str(out), *TRAIN]) == 0

    def stopped(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(train_module, "train", stopped)
    assert main(["train", "evasion", "--out", str(out), "--replace", *TRAIN]) == 130
    assert not any((out / name).exists() for name in
                   ("checkpoint.json", "log.csv", "best.plan", "config.toml", "settings.json"))


def test_the_lock_holder_removes_what_a_killed_writer_left(tmp_path, capsys):
    """write_atomic killed mid-write (SIGKILL) leaves its temporary file; the next run to
    hold the folder removes such files and nothing else."""
    from samuel.run.checkpoint import write_atomic

    out = tmp_path / "run"
    assert main(["train", "reach", "--generations", "1", "--population", "4", "--episodes",
                 "2", "--workers", "1", "--quiet", "--out", str(out)]) == 0
    stale = [out / ".checkpoint.json.k3j_9xq2.tmp", out / ".log.csv.abcdefgh.tmp"]
    for p in stale:
        p.write_text("{half a checkp")
    kept = [out / ".notes.tmp", out / "mine.tmp", out / ".mine.abcdefgh.tmp"]
    for p in kept:
        p.write_text("the user's")
    assert main(["train", "--resume", str(out), "--generations", "2", "--quiet"]) == 0
    assert not any(p.exists() for p in stale) and all(p.exists() for p in kept)
    write_atomic(out / "x.txt", "x")  # its own temporary is gone once it returns
    assert sorted(p.name for p in out.iterdir() if p.name.endswith(".tmp")) == \
        [".mine.abcdefgh.tmp", ".notes.tmp", "mine.tmp"]
    capsys.readouterr()


def test_replace_keeps_what_is_not_a_samuel_runs_and_the_seed_it_reads(tmp_path, capsys):
    out = tmp_path / "run"
    out.mkdir()
    (out / "checkpoint.json").write_text('{"epoch": 3}')  # another program's
    (out / "log.csv").write_text("epoch,loss\n")
    assert main(["train", "reach", "--out", str(out), "--replace", *TRAIN]) == 2
    assert "has a checkpoint.json that is not a samuel run's" in capsys.readouterr().err
    assert (out / "log.csv").read_text() == "epoch,loss\n"
    mine = tmp_path / "mine"
    assert main(["train", "reach", "--out", str(mine), *TRAIN]) == 0
    assert main(["train", "reach", "--out", str(mine), "--replace", "--init-rules",
                 str(mine / "best.plan"), *TRAIN]) == 2
    assert "is one of the files --replace removes" in capsys.readouterr().err
    assert (mine / "best.plan").is_file()


def test_train_refuses_a_reproduce_folder(tmp_path, capsys):
    for where, name in (("table", "table1.json"), ("run", "result.json")):
        out = tmp_path / where
        out.mkdir()
        (out / name).write_text("{}")
        (out / "best.plan").write_text("# the table's\n")
        assert main(["train", "reach", "--out", str(out), *TRAIN]) == 2
        assert f"holds a samuel reproduce's results (it has {name})" in \
            capsys.readouterr().err
        assert (out / "best.plan").read_text() == "# the table's\n"


def test_the_checkpoint_is_written_before_the_log_row(tmp_path, monkeypatch):
    """A stop between the two leaves the log a row short of the checkpoint, which resume
    rewrites the log from, never a row ahead (a stop message counted one more)."""
    from samuel.run import train as train_module

    real = train_module.RunWriter.on_generation

    def stop_at_1(self, learner, record):
        if record["generation"] == 1:
            raise KeyboardInterrupt
        real(self, learner, record)

    monkeypatch.setattr(train_module.RunWriter, "on_generation", stop_at_1)
    out = tmp_path / "run"
    assert main(["train", "reach", "--out", str(out), "--generations", "3", *TRAIN[2:]]) \
        == 130
    assert '"generation": 2' in (out / "checkpoint.json").read_text()  # 0 and 1 done
    assert len((out / "log.csv").read_text().splitlines()) == 2  # header, generation 0
