"""The modes of Fig. 3, one module each: selection (nominal and the choice of the next mode), step
climb, step descent, ditch crossing, emergency stop. Each holds its stages in order (Fig. 5)."""
from ..stage import DITCH_CROSSING, EMERGENCY_STOP, NOMINAL, STEP_CLIMB, STEP_DESCENT
from . import climb, descent, ditch, emergency, selection

STAGES = {NOMINAL: selection.STAGES, STEP_CLIMB: climb.STAGES, STEP_DESCENT: descent.STAGES,
          DITCH_CROSSING: ditch.STAGES, EMERGENCY_STOP: emergency.STAGES}
