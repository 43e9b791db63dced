"""The per-period vector: packed from one table, read back by the views at the same offsets."""

from __future__ import annotations

import math

import numpy as np

from companion.control import ControlTerms
from companion.core import StepOutput
from companion.fdd.ukf import Estimate
from companion.log.channels import LAYOUT, SIZE, build_views, step_values
from companion.state import state_vector


def _distinct_step() -> tuple[StepOutput, np.ndarray]:
    """A step whose every number is different, so a swapped field shows."""
    counter = iter(range(1000))

    def nums(n: int) -> np.ndarray:
        return np.array([float(next(counter)) for _ in range(n)])

    x = state_vector(nums(3), nums(3), nums(3) / 100.0, nums(3) / 100.0)
    reference = np.vstack([nums(3), nums(3), nums(3), np.zeros((2, 3))])
    x_ref = nums(12) / 100.0
    terms = ControlTerms(nums(4), nums(4), nums(4), nums(4))
    estimate = Estimate(w_hat=nums(4), w_std=nums(4), nis=float(next(counter)), reset=None)
    out = StepOutput(
        t_s=float(next(counter)),
        pwm_norm=nums(4),
        pwm_us=[1500, 1501, 1502, 1503],
        saturated=np.array([True, False, True, False]),
        reference=reference,
        x_ref=x_ref,
        terms=terms,
        pwm_add=nums(4),
        estimate=estimate,
        gamma_hat=(0.9, 0.8, 0.7, 0.6),
        events=(),
    )
    return out, x


def test_every_field_lands_at_its_offset() -> None:
    out, x = _distinct_step()
    v = step_values(out, x)
    assert len(v) == SIZE
    assert all(type(e) is float for e in v)  # what the recorder pickles: plain floats only

    def at(name: str) -> list[float]:
        a, b = LAYOUT[name]
        return v[a:b]

    assert at("t") == [out.t_s]
    assert at("x") == x.tolist()
    assert at("ref") == out.reference[:3].ravel().tolist()
    assert at("att_ref") == [out.x_ref[6], out.x_ref[8]]  # theta, phi of (43)
    assert at("w_hat") == out.estimate.w_hat.tolist()
    assert at("w_std") == out.estimate.w_std.tolist()
    assert at("nis") == [out.estimate.nis]
    assert at("gamma") == [0.9, 0.8, 0.7, 0.6]
    assert at("pwm_nom") == out.terms.pwm_nom.tolist()
    assert at("pwm_add") == out.pwm_add.tolist()
    assert at("pwm_cmd") == out.pwm_norm.tolist()
    assert at("saturated") == [1.0, 0.0, 1.0, 0.0]
    assert at("wrench_ff") == out.terms.wrench_ff.tolist()
    assert at("wrench_fb") == out.terms.wrench_fb.tolist()
    assert at("integrator") == out.terms.integrator.tolist()


def test_no_gamma_yet_is_nan_and_the_views_show_the_state_in_ned() -> None:
    out, x = _distinct_step()
    out = StepOutput(**{**out.__dict__, "gamma_hat": None})
    v = step_values(out, x)
    a, b = LAYOUT["gamma"]
    assert all(math.isnan(g) for g in v[a:b])
    views = dict(build_views(0, 0, v))
    state = views["vehicle_state"]
    # north = x, east = -y, down = -z (SPEC 2.2)
    assert state["pos_ned_m"] == (x[0], -x[2], -x[4])
    assert state["vel_ned_mps"] == (x[1], -x[3], -x[5])
