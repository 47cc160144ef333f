"""Operating modes of the HCU (paper section 3.1): the numbers recorded in ``hcu.mode``."""

EV, HEV, REGEN, ENGINE_ONLY = 0, 1, 2, 3
