#!/usr/bin/env python3
"""A Unitree G1's low-level interface for the G1 driver's tests, built on
Unitree's own Python SDK (PyPI `unitree-sdk2`, the unitree_sdk2_python
package): its `unitree_hg` LowCmd_ and LowState_ types, generated from the
vendor's IDL, over Eclipse Cyclone DDS with the SDK channels' default QoS,
and its CRC. It shares no code with the driver.

It reads `rt/arm_sdk`, drops a command whose CRC the SDK does not
reproduce, blends the arm joints (12-28) toward each command by the weight
in motor 29's q as the arm SDK does, and publishes `rt/lowstate` every 5 ms.
It prints "ready" once its endpoints exist and, when its standard input
closes, one JSON line: the commands it took, those it dropped, and the
weights and left-shoulder targets it saw.

    g1_unitree_sdk.py DOMAIN [--corrupt-state-crc]
    g1_unitree_sdk.py --check      exits 0 when the SDK loads
"""

import json
import platform
import sys
import threading
import time
import types


def load_sdk():
    """The SDK's types and CRC. Two gaps of the 1.0.1 wheel are bridged:
    its `__init__` imports a `b2` subpackage the wheel lacks (an empty
    module stands in; nothing here uses it), and its CRC loads a native
    `lib/crc_amd64.so` the wheel lacks too, so the SDK's own pure-Python
    CRC (the one it uses off Linux) is taken."""
    sys.modules.setdefault("unitree_sdk2py.b2", types.ModuleType("unitree_sdk2py.b2"))
    from unitree_sdk2py.idl.default import unitree_hg_msg_dds__LowState_
    from unitree_sdk2py.idl.unitree_hg.msg.dds_ import LowCmd_, LowState_
    from unitree_sdk2py.utils.crc import CRC

    system = platform.system
    platform.system = lambda: "not Linux"
    try:
        crc = CRC()
    finally:
        platform.system = system
    return LowCmd_, LowState_, unitree_hg_msg_dds__LowState_, crc


ARM_JOINTS = range(12, 29)
WEIGHT_MOTOR = 29
LEFT_SHOULDER_PITCH = 15
MODE_MACHINE = 5


def main():
    if sys.argv[1:] == ["--check"]:
        load_sdk()
        import cyclonedds.domain  # noqa: F401

        return
    LowCmd_, LowState_, new_state, crc = load_sdk()
    from cyclonedds.domain import DomainParticipant
    from cyclonedds.pub import DataWriter
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic

    domain = int(sys.argv[1])
    corrupt = "--corrupt-state-crc" in sys.argv[2:]
    dp = DomainParticipant(domain)
    # As the SDK's ChannelSubscriber and ChannelPublisher make them (no QoS given).
    commands = DataReader(dp, Topic(dp, "rt/arm_sdk", LowCmd_))
    states = DataWriter(dp, Topic(dp, "rt/lowstate", LowState_))

    ready = json.loads(sys.stdin.readline())  # the arm joints' start, by vendor index
    q = [0.0] * 35
    for k, v in ready.items():
        q[int(k)] = float(v)
    own = list(q)
    seen = {"commands": 0, "bad_crc": 0, "weights": [], "left_shoulder_q": [], "gains": None}
    stop = threading.Event()

    def serve():
        tick = 0
        while not stop.is_set():
            time.sleep(0.005)
            tick += 5
            for c in commands.take(N=100):
                if not isinstance(c, LowCmd_):
                    continue  # an invalid sample: the driver's writer went away
                if crc.Crc(c) != c.crc:
                    seen["bad_crc"] += 1
                    continue
                w = min(max(c.motor_cmd[WEIGHT_MOTOR].q, 0.0), 1.0)
                for k in ARM_JOINTS:
                    q[k] = (1.0 - w) * own[k] + w * c.motor_cmd[k].q
                m = c.motor_cmd[LEFT_SHOULDER_PITCH]
                seen["commands"] += 1
                seen["weights"].append(c.motor_cmd[WEIGHT_MOTOR].q)
                seen["left_shoulder_q"].append(m.q)
                seen["gains"] = seen["gains"] or [m.kp, m.kd, m.mode]
            s = new_state()
            s.mode_machine = MODE_MACHINE
            s.tick = tick
            for k in range(35):
                s.motor_state[k].mode = 1
                s.motor_state[k].q = q[k]
            s.crc = crc.Crc(s) ^ (1 if corrupt else 0)
            states.write(s)

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    print("ready", flush=True)
    sys.stdin.read()
    stop.set()
    thread.join()
    print(json.dumps(seen), flush=True)


if __name__ == "__main__":
    main()
