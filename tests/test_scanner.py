"""The scanner model: validated on construction, built whole from a plan's parameters."""

from __future__ import annotations

import dataclasses
import re

import pytest

import osm_kls
from osm_kls.scanner import Scanner

PAPER = Scanner(d_min=2.0, d_max=20.0, min_incidence=30.0, l_eval=1.0)


def test_a_plan_config_gives_its_scanner_whole():
    config = osm_kls.PlanConfig(d_min=1.0, d_max=15.0, min_incidence=20.0, l_eval=0.5)
    assert config.scanner == Scanner(d_min=1.0, d_max=15.0, min_incidence=20.0, l_eval=0.5)
    assert osm_kls.PlanConfig().scanner == PAPER
    with pytest.raises(dataclasses.FrozenInstanceError):
        config.scanner.d_max = 30.0  # type: ignore[misc]


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"l_eval": 0.0}, "l_eval must be > 0, got 0.0"),
        ({"d_max": -1.0}, "d_max must be > 0, got -1.0"),
        ({"d_min": -0.5}, "d_min must be >= 0, got -0.5"),
        ({"d_min": 20.0}, "d_min (20.0) must be smaller than d_max (20.0)"),
        ({"min_incidence": 90.0}, "min_incidence must be in [0, 90) degrees, got 90.0"),
        ({"min_incidence": -1.0}, "min_incidence must be in [0, 90) degrees, got -1.0"),
    ],
)
def test_a_value_out_of_range_is_refused_by_name_from_the_scanner_and_the_config(change, message):
    with pytest.raises(osm_kls.InvalidConfigError, match=f"^{re.escape(message)}$"):
        dataclasses.replace(PAPER, **change)
    with pytest.raises(osm_kls.InvalidConfigError) as raised:
        osm_kls.PlanConfig(**change)
    assert str(raised.value) == message
