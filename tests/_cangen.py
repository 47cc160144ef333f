"""Synthetic CAN material for tests and the benchmark: a realistic powertrain
DBC (10 messages, 42 signals, Intel and Motorola byte order, signed and scaled
signals, value tables, one multiplexed message) and candump logs of random
frames for it."""

from __future__ import annotations

import numpy as np

POWERTRAIN_DBC = '''VERSION ""

NS_ :

BS_:

BU_: HCU ECU MCU BMS TCU

BO_ 256 HCU_Cmd: 8 HCU
 SG_ EngTorqueCmd : 0|16@1- (0.1,0) [-3276.8|3276.7] "Nm" ECU
 SG_ MotTorqueCmd : 16|16@1- (0.1,0) [-3276.8|3276.7] "Nm" MCU
 SG_ HcuMode : 32|3@1+ (1,0) [0|7] "" ECU
 SG_ ClutchPosCmd : 35|10@1+ (0.001,0) [0|1.023] "rad" TCU
 SG_ AliveCounter : 60|4@1+ (1,0) [0|15] "" ECU

BO_ 257 ECU_Status: 8 ECU
 SG_ EngSpeed : 7|16@0+ (0.125,0) [0|8191.875] "rpm" HCU
 SG_ EngTorque : 23|16@0- (0.1,-20) [-3296.8|3256.7] "Nm" HCU
 SG_ EngMode : 39|2@0+ (1,0) [0|3] "" HCU
 SG_ FuelRate : 37|14@0+ (0.05,0) [0|819.15] "L/h" HCU
 SG_ CoolantTemp : 63|8@0+ (1,-40) [-40|215] "degC" HCU

BO_ 258 MCU_Status: 8 MCU
 SG_ MotSpeed : 0|16@1- (1,0) [-32768|32767] "rpm" HCU
 SG_ MotTorque : 16|12@1- (0.5,0) [-1024|1023.5] "Nm" HCU
 SG_ MotTemp : 28|8@1+ (1,-40) [-40|215] "degC" HCU
 SG_ InvState : 36|4@1+ (1,0) [0|15] "" HCU
 SG_ DcPower : 40|24@1- (1,0) [-8388608|8388607] "W" HCU

BO_ 259 BMS_Pack: 8 BMS
 SG_ PackVoltage : 7|12@0+ (0.25,0) [0|1023.75] "V" HCU
 SG_ PackCurrent : 11|16@0- (0.05,0) [-1638.4|1638.35] "A" HCU
 SG_ Soc : 27|10@0+ (0.1,0) [0|102.3] "%" HCU
 SG_ BmsState : 49|3@0+ (1,0) [0|7] "" HCU

BO_ 260 BMS_Cells: 8 BMS
 SG_ CellMux M : 0|8@1+ (1,0) [0|255] "" HCU
 SG_ CellVoltMin m0 : 8|16@1+ (0.001,0) [0|65.535] "V" HCU
 SG_ CellVoltMax m0 : 24|16@1+ (0.001,0) [0|65.535] "V" HCU
 SG_ CellTempMin m1 : 8|8@1- (1,0) [-128|127] "degC" HCU
 SG_ CellTempMax m1 : 16|8@1- (1,0) [-128|127] "degC" HCU
 SG_ Balancing m2 : 15|32@0+ (1,0) [0|4294967295] "" HCU

BO_ 261 TCU_Status: 8 TCU
 SG_ GearActual : 0|4@1+ (1,0) [0|15] "" HCU
 SG_ GearTarget : 4|4@1+ (1,0) [0|15] "" HCU
 SG_ AmtState : 8|2@1+ (1,0) [0|3] "" HCU
 SG_ InputShaftSpeed : 23|16@0+ (0.25,0) [0|16383.75] "rpm" HCU
 SG_ OutputShaftSpeed : 39|16@0+ (0.25,0) [0|16383.75] "rpm" HCU

BO_ 262 Clutch_Status: 6 TCU
 SG_ ClutchPos : 0|12@1+ (0.0005,0) [0|2.0475] "rad" HCU
 SG_ ClutchState : 12|2@1+ (1,0) [0|3] "" HCU
 SG_ ClutchTorque : 16|16@1- (0.2,0) [-6553.6|6553.4] "Nm" HCU

BO_ 263 Vehicle_Dyn: 8 ECU
 SG_ VehSpeed : 0|16@1+ (0.01,0) [0|655.35] "km/h" HCU
 SG_ LongAccel : 16|16@1- (0.001,0) [-32.768|32.767] "m/s^2" HCU
 SG_ Distance : 32|32@1+ (0.1,0) [0|429496729.5] "m" HCU

BO_ 264 Driver_Input: 4 ECU
 SG_ AccelPedal : 0|8@1+ (0.4,0) [0|102] "%" HCU
 SG_ BrakePedal : 8|8@1+ (0.4,0) [0|102] "%" HCU
 SG_ BrakeTorque : 23|16@0+ (0.5,0) [0|32767.5] "Nm" HCU

BO_ 265 HCU_Internal: 8 HCU
 SG_ DemandTorque : 7|16@0- (0.1,0) [-3276.8|3276.7] "Nm" ECU
 SG_ ShiftPhase : 16|2@1+ (1,0) [0|3] "" ECU
 SG_ ClutchPhase : 18|2@1+ (1,0) [0|3] "" ECU
 SG_ EcmsMu : 39|16@0+ (0.0001,0) [0|6.5535] "" ECU

VAL_ 256 HcuMode 0 "EV" 1 "HEV" 2 "Regen" 3 "EngineOnly" ;
VAL_ 257 EngMode 0 "OffIdle" 1 "Throttle" 2 "SpeedControl" ;
VAL_ 258 InvState 0 "Off" 1 "Standby" 2 "Run" 3 "Fault" ;
VAL_ 259 BmsState 0 "Init" 1 "Ready" 2 "Charging" 3 "Fault" ;
VAL_ 261 GearActual 0 "Neutral" 1 "First" 2 "Second" 3 "Third" 4 "Fourth" 5 "Fifth" 6 "Sixth" ;
VAL_ 261 AmtState 0 "Engaged" 1 "Neutral" 2 "SpeedTesting" ;
VAL_ 262 ClutchState 0 "Open" 1 "Slip" 2 "Lock" ;
'''

#: nominal rates [Hz] of the messages above, for realistic logs
RATES = {256: 100, 257: 100, 258: 100, 259: 50, 260: 30, 261: 50, 262: 100, 263: 50, 264: 50, 265: 20}
LENGTHS = {256: 8, 257: 8, 258: 8, 259: 8, 260: 8, 261: 8, 262: 6, 263: 8, 264: 4, 265: 8}


def random_frames(n: int, seed: int = 0):
    """``n`` frames of the powertrain DBC: times [s] (increasing, POSIX-like),
    IDs (by the message rates), payloads of random bytes (the multiplexer of
    message 260 drawn from its valid values 0..2)."""
    rng = np.random.default_rng(seed)
    ids = np.array(sorted(RATES))
    p = np.array([RATES[i] for i in ids], dtype=float)
    frame_ids = rng.choice(ids, size=n, p=p / p.sum())
    total_rate = p.sum()
    t = 1_700_000_000.0 + np.cumsum(rng.exponential(1.0 / total_rate, size=n).round(6) + 1e-6)
    data = rng.integers(0, 256, size=(n, 8), dtype=np.uint8)
    mux = frame_ids == 260
    data[mux, 0] = rng.integers(0, 3, size=int(mux.sum()))
    lengths = np.array([LENGTHS[i] for i in frame_ids.tolist()])
    return t, frame_ids, data, lengths


def write_candump(path, t, ids, data, lengths, iface="can0", ext=None) -> None:
    """A candump ``-l`` file of the given frames (vectorised formatting)."""
    # hex of the whole matrix at once (a million frames in about a second)
    h = np.frombuffer(data.tobytes().hex().upper().encode(), dtype="S2").reshape(len(t), -1)
    rows = [b"".join(r[:n]).decode() for r, n in zip(h, np.asarray(lengths).tolist())]
    ext = np.zeros(len(t), dtype=bool) if ext is None else ext
    with open(path, "w") as f:
        f.write("".join(f"({ti:.6f}) {iface} {(f'{i:08X}' if e else f'{i:03X}')}#{r}\n"
                        for ti, i, e, r in zip(t.tolist(), ids.tolist(), ext.tolist(), rows)))
