"""The regulators' design (controller/loop_design.py): the gains in controllers/situational.toml
are the design's, and they keep every loop stable, with margin, at up to 30 ms of delay."""
from __future__ import annotations

import pytest

from controller import load_settings
from controller.loop_design import (DESIGN_DELAY, HEADING_EFFICIENCIES, HEADING_EFFICIENCY, HEADING_GAIN_MARGIN_DB,
                                   PHASE_MARGIN_DEG, design_heading, designed_gains, heading_margins, heading_stable,
                                   margins, plant_models, stable)
from controller.settings import Gains
from interface.vehicle import load_vehicle

PARAMS = load_vehicle()
MODELS = plant_models(PARAMS)
DESIGNED = designed_gains(PARAMS)


def test_the_settings_hold_the_designed_gains():
    s = load_settings(PARAMS, 0.3)
    assert {"wheel": s.wheel_gains, "bend": s.bend_gains, "extension": s.extension_gains} == DESIGNED


@pytest.mark.parametrize("loop", sorted(MODELS))
def test_each_loop_keeps_its_phase_margin_at_the_worst_delay_and_is_stable_at_every_delay(loop):
    gains, models = DESIGNED[loop], MODELS[loop]
    assert margins(models[0], gains, DESIGN_DELAY).phase_deg == pytest.approx(PHASE_MARGIN_DEG, abs=1.0)
    for model in models:
        for delay in range(DESIGN_DELAY + 1):
            assert stable(model, gains, delay), (model.name, delay)
            m = margins(model, gains, delay)
            assert m.phase_deg > 25.0 and m.gain_db > 5.0, (model.name, delay, m)


def test_the_zero_delay_wheel_gains_made_a_free_wheel_unstable_at_20_ms():
    # the gains before this design (kp 3, ki 15), tuned without delay: the wheel in the air
    free = MODELS["wheel"][0]
    old = Gains(kp=3.0, ki=15.0, kd=0.0)
    assert stable(free, old, 0) and stable(free, old, 1)
    assert not stable(free, old, 2) and not stable(free, old, 3)


def test_the_settings_hold_the_designed_heading_gains_and_they_keep_their_margins():
    s = load_settings(PARAMS, 0.3)
    designed = design_heading(PARAMS)
    assert s.heading_gains == designed
    m = heading_margins(PARAMS, designed, DESIGN_DELAY, HEADING_EFFICIENCY)
    assert m.phase_deg >= PHASE_MARGIN_DEG and m.gain_db >= HEADING_GAIN_MARGIN_DB - 0.1
    for efficiency in HEADING_EFFICIENCIES:   # half the design's efficiency to three times it
        for delay in range(DESIGN_DELAY + 1):
            assert heading_stable(PARAMS, designed, delay, efficiency), (efficiency, delay)
    # a loop twice as fast would not keep its gain margin at the design's efficiency
    faster = Gains(kp=2 * designed.kp, ki=4 * designed.ki, kd=0.0)
    assert heading_margins(PARAMS, faster, DESIGN_DELAY, HEADING_EFFICIENCY).gain_db < HEADING_GAIN_MARGIN_DB
