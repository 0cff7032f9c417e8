"""Spec sections for plants (``plant:``), one model per ``kind``."""

from __future__ import annotations

from typing import Annotated, Union

from pydantic import Field

from .plant_kp import KPWirePlant
from .plant_replay import ReplayPlantSection
from .plant_serial import SerialPlantSection
from .plant_sim import SimulatedWirePlant

Plant = Annotated[Union[SimulatedWirePlant, KPWirePlant, ReplayPlantSection, SerialPlantSection],
                  Field(discriminator="kind")]
