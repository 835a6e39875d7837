"""Third-party chatter kept off stdout: what C code writes to file descriptor 1 (mdtraj's DCD reader)
is logged at DEBUG instead, and the process's stdout works as before after the block."""

import logging
import os

import numpy as np
from mdtraj.formats import DCDTrajectoryFile

from omm_coreshell.analysis.pipeline import frame_count
from omm_coreshell.run.quiet import keep_off_stdout, keep_off_stdout_iter


def _dcd(path, n_frames=3, n_atoms=5):
    with DCDTrajectoryFile(str(path), "w") as fh:
        fh.write(np.zeros((n_frames, n_atoms, 3), np.float32))
    return path


def test_descriptor_1_is_caught_and_logged(capfd, caplog):
    caplog.set_level(logging.DEBUG, logger="omm_coreshell")
    with keep_off_stdout(what="C"):
        os.write(1, b"from C, line one\nline two\n")
    print("after the block", flush=True)
    out = capfd.readouterr().out
    assert out == "after the block\n"
    assert [r.getMessage() for r in caplog.records] == ["C: from C, line one", "C: line two"]
    assert all(r.levelno == logging.DEBUG for r in caplog.records)


def test_mdtraj_dcd_messages_stay_off_stdout(tmp_path, capfd, caplog):
    """mdtraj prints 'dcdplugin) ...' on every open: frame_count (and the other readers) keep it off."""
    path = _dcd(tmp_path / "t.dcd")
    capfd.readouterr()
    with DCDTrajectoryFile(str(path)) as fh:  # unwrapped: the chatter is there to be kept off
        len(fh)
    assert "dcdplugin)" in capfd.readouterr().out
    caplog.set_level(logging.DEBUG, logger="omm_coreshell")
    assert frame_count(path) == 3
    assert capfd.readouterr().out == ""
    assert any("dcdplugin)" in r.getMessage() for r in caplog.records)


def test_the_iterator_catches_only_its_own_steps(capfd):
    def chatty():
        for k in range(3):
            os.write(1, f"inside {k}\n".encode())
            yield k

    got = []
    for k in keep_off_stdout_iter(chatty()):
        print(f"loop {k}", flush=True)
        got.append(k)
    assert got == [0, 1, 2]
    assert capfd.readouterr().out == "loop 0\nloop 1\nloop 2\n"
