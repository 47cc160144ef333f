"""The discrete states the loop's state machines take (recorded as numbers in the channels)."""

OPEN, SLIP, LOCK = 0, 1, 2  # clutch, paper Fig. 4 (``clutch.state``)
ENGAGED, NEUTRAL, SPEED_TEST = 0, 1, 2  # AMT, paper Fig. 5 (``amt.state``)
