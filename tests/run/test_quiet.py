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


def test_cli_export_output_is_its_own_and_verbose_shows_the_chatter(thin_compression, tmp_path, capfd):
    """``omm-coreshell export`` writes one line to stdout; -v puts mdtraj's lines on stderr (debug),
    -q shows nothing but warnings."""
    from omm_coreshell.cli.main import main, parse_args

    folder, _ = thin_compression

    def export(out, *extra):
        argv = ["export", str(folder), "--format", "xyz", "--out", str(tmp_path / out), *extra]
        return main(parse_args(argv))

    capfd.readouterr()
    assert export("a") == 0
    out, err = capfd.readouterr()
    assert out == f"wrote {tmp_path / 'a' / 'shell.xyz'}\n" and "dcdplugin" not in err
    assert export("b", "-v") == 0
    out, err = capfd.readouterr()
    assert "dcdplugin" not in out and "debug: mdtraj: dcdplugin) " in err
    assert export("c", "-q") == 0
    assert capfd.readouterr().err == ""


def test_configure_logging_levels_and_one_handler(capfd):
    from omm_coreshell.cli.main import configure_logging

    log = logging.getLogger("omm_coreshell.sweep.execute")
    try:
        cases = [
            ((False, False), ["i", "warning: w"]),
            ((True, False), ["debug: d", "i", "warning: w"]),
            ((False, True), ["warning: w"]),
        ]
        for (verbose, quiet), expected in cases:
            configure_logging(verbose, quiet)
            configure_logging(verbose, quiet)  # again: still one handler
            capfd.readouterr()
            log.debug("d")
            log.info("i")
            log.warning("w")
            assert capfd.readouterr().err.splitlines() == expected, (verbose, quiet)
    finally:
        configure_logging()


def test_python_dash_m_is_the_command_line():
    import subprocess
    import sys

    import omm_coreshell

    command = [sys.executable, "-m", "omm_coreshell", "--version"]
    done = subprocess.run(command, capture_output=True, text=True)
    assert done.returncode == 0 and done.stdout.strip() == f"omm-coreshell {omm_coreshell.__version__}"
