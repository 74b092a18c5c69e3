"""A policy server speaking the openpi websocket protocol with the
openpi-client package's own msgpack_numpy codec, for the tests. It sends
its metadata first, then answers each observation with an action chunk:
the robot's state with the first joint moved a little further each time.
Other modes misbehave as broken servers do. It prints "ready PORT" once
listening on 127.0.0.1, writes what it received to RECORD (JSON), and
stops when its standard input closes.

    python3 openpi_policy.py MODE RECORD
    MODE: follow | disconnect | garbage | stall | error | ping-stall | ping-silent

ping-stall answers the handshake with its metadata, then never answers an
observation; ping-silent never sends its metadata. Both keep the
connection alive meanwhile with websocket keepalive pings every 0.25 s
(websockets' ping_interval, 20 s by default), as a stuck server does, and
write the round trip of the last ping the client answered to RECORD
({"ping_latency_s": ...}, 0 until one was answered).
"""

import json
import sys
import threading
import time

import numpy as np
import websockets.sync.server
from openpi_client import msgpack_numpy

mode, record_path = sys.argv[1], sys.argv[2]
seen = []
HORIZON = 5


PINGING = mode in ("ping-stall", "ping-silent")


def keep_pinging(ws):
    """Never answer; say how the client answers the keepalive pings."""
    while True:
        with open(record_path, "w") as f:
            json.dump({"ping_latency_s": ws.latency}, f)
        time.sleep(0.1)


def handler(ws):
    if mode == "ping-silent":
        keep_pinging(ws)
    ws.send(msgpack_numpy.packb({"policy": "scripted", "horizon": HORIZON}))
    for message in ws:
        obs = msgpack_numpy.unpackb(message)
        image, state = obs["observation/image"], obs["observation/state"]
        seen.append(
            {
                "keys": sorted(obs.keys()),
                "image_shape": list(image.shape),
                "image_dtype": str(image.dtype),
                "state": state.tolist(),
                "state_dtype": str(state.dtype),
                "prompt": obs["prompt"],
            }
        )
        with open(record_path, "w") as f:
            json.dump(seen, f)
        if mode == "disconnect":
            ws.close()
            return
        if mode == "garbage":
            ws.send(b"\xc1\x00\xff")
            continue
        if mode == "stall":
            threading.Event().wait(3600)
        if mode == "ping-stall":
            keep_pinging(ws)
        if mode == "error":
            ws.send("Traceback (most recent call last):\n  ValueError: bad observation")
            continue
        actions = np.tile(state.astype(np.float32), (HORIZON, 1))
        actions[:, 0] += np.linspace(0.01, 0.05, HORIZON, dtype=np.float32)
        ws.send(msgpack_numpy.packb({"actions": actions, "server_timing": {"infer_ms": 1.0}}))


server = websockets.sync.server.serve(
    handler,
    "127.0.0.1",
    0,
    compression=None,
    max_size=None,
    ping_interval=0.25 if PINGING else 20,
)
port = server.socket.getsockname()[1]
threading.Thread(target=server.serve_forever, daemon=True).start()
print(f"ready {port}", flush=True)
sys.stdin.read()
server.shutdown()
