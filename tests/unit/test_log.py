"""Library messages go through logging: a library user silences them, the workflow log
and the command line get the progress lines."""

import logging
import sys

import pytest

from sgdstat.cli import main
from sgdstat.log import configure
from sgdstat.pipeline import fit_material
from sgdstat.synth import NoiseModel, synthesize
from sgdstat.workflow_config import log_to_file

DIMS = (8, 8, 16)


def tiny(name="tiny"):
    return synthesize("ggx", "green-plastic", dims=DIMS,
                      noise=NoiseModel(kind="lognormal", sigma=0.03),
                      name=name)


@pytest.fixture
def workflow_log(tmp_path, monkeypatch):
    """``log_to_file`` into a temporary file; stderr and the ``sgdstat`` logger restored."""
    logger = logging.getLogger("sgdstat")
    monkeypatch.setattr(sys, "stderr", sys.stderr)
    monkeypatch.setattr(logger, "handlers", [])
    monkeypatch.setattr(logger, "level", logger.level)
    path = tmp_path / "rule.log"
    handle = log_to_file(path)
    yield path, handle
    handle.close()


def test_progress_lines_are_log_records_of_the_module_loggers(caplog):
    with caplog.at_level(logging.INFO, logger="sgdstat"):
        fit_material(tiny(), "ggx", subsample=0, channels=["red"], laplace=False)
    names = {r.name for r in caplog.records}
    assert names == {"sgdstat.synth", "sgdstat.pipeline"}, names
    assert "tiny red: fitting ggx to" in caplog.text
    assert all(r.levelno == logging.INFO for r in caplog.records)


def test_a_library_user_silences_them(caplog, capsys):
    caplog.set_level(logging.WARNING, logger="sgdstat")
    fit_material(tiny(), "ggx", subsample=0, channels=["red"], laplace=False)
    assert caplog.records == []
    assert capsys.readouterr().err == ""


def test_the_workflow_log_gets_the_progress_lines(workflow_log):
    path, handle = workflow_log
    fit_material(tiny("gp"), "ggx", subsample=0, channels=["red"], laplace=False)
    print("the script's own line", file=handle)
    lines = path.read_text().splitlines()
    assert any(" INFO sgdstat.synth: gp red: evaluating ggx on a 8x8x16 grid" in x
               for x in lines), lines
    fit = [x for x in lines if " INFO sgdstat.pipeline: gp red: " in x]
    assert len(fit) == 2 and "fitting ggx to" in fit[0] and "objective" in fit[1], lines
    assert lines[-1] == "the script's own line"


def test_configure_is_undone(capsys):
    logger = logging.getLogger("sgdstat")
    before = (list(logger.handlers), logger.level)
    undo = configure(sys.stderr, "%(name)s|%(message)s")
    logging.getLogger("sgdstat.x").info("shown")
    undo()
    logging.getLogger("sgdstat.x").info("not shown")
    assert capsys.readouterr().err == "sgdstat.x|shown\n"
    assert (list(logger.handlers), logger.level) == before


def test_each_command_prints_its_lines_once(tmp_path, capsys):
    for name in ("a", "b"):
        out = tmp_path / f"{name}.binary"
        assert main(["synth", "--material", "green-plastic", "--out", str(out),
                     "--grid", *map(str, DIMS)]) == 0
        err = capsys.readouterr().err.splitlines()
        assert err.count(f"sgdstat synth: wrote {out}") == 1, err
        assert sum("evaluating sgd" in x for x in err) == 3, err
