"""Progress as a context (``nacjax.progress``): lines shown by default, none inside
``quiet()``, the setting restored on leaving a block; a program reports the simulated
time only where it was made inside ``live()`` with lines shown."""

from __future__ import annotations

from nacjax import progress
from nacjax.experiments import get_config
from nacjax.scenario.program import program


def test_lines_are_shown_unless_quiet_and_each_block_restores_the_setting(capsys):
    progress.say("one")
    with progress.quiet():
        progress.say("two")
        with progress.showing(True):
            progress.say("three")
        progress.say("four")
        assert not progress.shown()
    progress.say("five")
    assert capsys.readouterr().out.split() == ["one", "three", "five"]
    assert progress.shown()


def test_a_block_left_by_an_error_restores_the_setting():
    try:
        with progress.quiet():
            raise RuntimeError
    except RuntimeError:
        pass
    assert progress.shown() and not progress.in_programs()


def test_only_programs_made_live_with_lines_shown_report_the_time():
    assert not progress.in_programs()
    with progress.live():
        assert progress.in_programs()
        with progress.quiet():
            assert not progress.in_programs()
    assert not progress.in_programs()
    cfg = get_config("pendulum-friction", {"duration_s": 3.0})
    plain = program(cfg)
    with progress.live(), progress.quiet():
        assert program(cfg) is plain  # quiet: the same program, no callback compiled in
    with progress.live():
        live = program(cfg)
        assert live is not plain and program(cfg) is live  # one cached program each
    assert program(cfg) is plain
