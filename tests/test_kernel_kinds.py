"""The time loop is compiled per kind of program: which kind a program takes, that a
creep compiles (or loads) no imposed-rate or Rodas4 step, that a stage outside the
compiled kind fails loudly, and the one-line notice of a first compilation."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest
from numba import njit

import hlcreep
from hlcreep.kernels import notice
from hlcreep.kernels import program as kp
from hlcreep.kernels import variants as kv
from hlcreep.kernels.operators import LIMITER_NONE, LIMITER_VANLEER

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def kind(modes, limiters, rodas):
    mode = [kp.MODE_STRESS if m == "stress" else kp.MODE_RATE for m in modes]
    return kv.kind_of(np.array(mode), np.array(limiters), rodas, kp.MODE_STRESS, LIMITER_NONE)


def test_kind_of_programs():
    assert kind(["stress"], [LIMITER_NONE], False) == kv.ROS23_STRESS
    assert kind(["stress", "stress"], [LIMITER_NONE] * 2, True) == kv.RODAS4_STRESS
    assert kind(["rate"], [LIMITER_VANLEER], False) == kv.ROS23_RATE
    # Rodas4 takes central faces only: a limited rate stage stays with Rosenbrock23
    assert kind(["rate"], [LIMITER_VANLEER], True) == kv.ROS23_RATE
    assert kind(["rate"], [LIMITER_NONE], True) == kv.RODAS4_RATE
    assert kind(["rate", "stress"], [LIMITER_VANLEER, LIMITER_NONE], False) == \
        kv.ROS23_STRESS | kv.ROS23_RATE


def test_entry_kind_is_the_smallest_that_holds_the_program():
    assert kv.entry_kind(kv.ROS23_STRESS) == kv.ROS23_STRESS
    assert kv.entry_kind(kv.ROS23_RATE) == kv.ROS23_RATE
    assert kv.entry_kind(kv.ROS23_STRESS | kv.ROS23_RATE) == kv.ROS23_STRESS | kv.ROS23_RATE
    assert kv.entry_kind(kv.RODAS4_STRESS) == kv.RODAS4_STRESS
    assert kv.entry_kind(kv.RODAS4_STRESS | kv.ROS23_RATE) == kv.ANY
    assert kv.entry_kind(kv.RODAS4_RATE) == kv.ANY
    for k in range(1, kv.ANY + 1):
        e = kv.entry_kind(k)
        assert k & ~e == 0 and e in kv.ENTRY_KINDS and e in kv.ENTRY_TEXT


def test_a_creep_compiles_no_rate_or_rodas4_step():
    # a new process: the in-tree cache holds the loops the other tests compiled, and
    # loading the creep loop from it must not load or compile any other step
    code = (
        "import json, hlcreep\n"
        "from hlcreep.kernels import rosenbrock, rodas, operators\n"
        "hlcreep.creep(0.3, 0.28, dsigma=0.2)\n"
        "print(json.dumps({n: len(f.signatures) for n, f in [\n"
        "    ('step_rate', rosenbrock.step_rate), ('step', rosenbrock.step),\n"
        "    ('rodas_stress', rodas.rodas_stress), ('rodas_step', rodas.rodas_step),\n"
        "    ('face_weights', operators.face_weights), ('rhs', operators.rhs)]}))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=ROOT, env=dict(os.environ, HLCREEP_QUIET="1"), check=True)
    counts = json.loads(out.stdout.strip().splitlines()[-1])
    assert counts == dict.fromkeys(counts, 0), counts


def test_a_stage_outside_the_compiled_kind_fails_loudly(monkeypatch):
    # force a start-up (an imposed-rate stage) onto the loop compiled for stress stages
    monkeypatch.setattr(kp, "entry_kind", lambda k: kv.ROS23_STRESS)
    with pytest.raises(RuntimeError, match="internal error"):
        hlcreep.startup(0.2, 0.26, 1e-2, estimate_error=False)


def test_the_compile_notice_is_one_line_per_part(capsys, monkeypatch):
    monkeypatch.delenv("HLCREEP_QUIET", raising=False)
    monkeypatch.setattr(notice, "_said", set())

    def twice(x):
        return 2.0 * x
    twice.__module__ = "hlcreep.kernels.test_notice_probe"
    with notice.part("a probe kernel", 1):
        f = njit(twice)
        assert f(1.5) == 3.0
        g = njit(twice)  # a second compilation of the same part says nothing
        assert g(2.5) == 5.0
    err = capsys.readouterr().err.splitlines()
    assert len([e for e in err if "compiling a probe kernel" in e]) == 1, err
    assert "about 1 s" in err[0] and "cached in" in err[0]
    monkeypatch.setenv("HLCREEP_QUIET", "1")
    notice.announce("something else", 1)
    assert "something else" not in capsys.readouterr().err
