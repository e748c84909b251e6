"""The paper's explicit scheme has a budget like the default solver: a run predicted,
from the measured cost of a step, to exceed max_wall is refused before it starts."""

import time

import pytest

import hlcreep
from hlcreep.solver import BudgetError


def test_a_long_paper_run_is_refused_at_once():
    t = time.perf_counter()
    # 1e8 steps of dt = 1e-5 on 8192 cells: hours
    with pytest.raises(BudgetError, match="max_wall") as e:
        hlcreep.creep(0.3, 0.28, dsigma=0.2, scheme="paper", t_end=1e3)
    assert e.value.budget == "max_wall"
    assert "1e+08 steps" in str(e.value) and "about" in str(e.value)
    assert time.perf_counter() - t < 30.0  # the probe, not the run (compilation included)


def test_max_wall_and_max_steps_are_paper_options():
    ds = hlcreep.creep(0.3, 0.28, dsigma=0.2, scheme="paper", t_end=0.05, N=256, dt=1e-3,
                       max_wall=60.0)
    assert ds.attrs["max_wall"] == 60.0
    assert 0.0 < ds.attrs["predicted_kernel_time"] < 60.0
    with pytest.raises(BudgetError, match="max_steps"):
        hlcreep.creep(0.3, 0.28, dsigma=0.2, scheme="paper", t_end=0.05, N=256, dt=1e-3,
                      max_steps=10)
    with pytest.raises(BudgetError, match="max_wall"):
        hlcreep.creep(0.3, 0.28, dsigma=0.2, scheme="paper", t_end=50.0, N=256, dt=1e-3,
                      max_wall=1e-6)


def test_the_cli_start_line_says_what_a_paper_run_will_cost(capsys):
    from hlcreep.cli import main

    code = main(["creep", "--alpha", "0.3", "--s-d", "0.28", "--dsigma", "0.2",
                 "--scheme", "paper", "--t-end", "1000"])
    err = capsys.readouterr().err
    assert code != 0
    start = err.splitlines()[0]
    assert "1e+08 steps to t = 1000" in start and "max_wall = 600 s" in start, start
    assert "over budget (max_wall)" in err
