#!/usr/bin/env python3
"""A joint_trajectory_controller stand-in on eProsima Fast DDS, for the ROS 2
driver's tests. Fast DDS itself (Debian's libfastrtps-dev) is reached through
`fastdds_bridge` (built from `fastdds_bridge.cpp`; its path in the
`FASTDDS_BRIDGE` environment variable), which carries serialised samples and
their sample identities; the messages and the controller are in `jtc.py`. The
services follow rmw_fastrtps's conventions: nothing is added to a sample, a
request is known by its sample identity (the writer named in its related
sample identity where the client set one), and the reply carries that identity
as its related sample identity.

    jtc_fastdds.py DOMAIN ACTION JOINT=START... [--mode MODE] [--record FILE]
"""

import collections
import os
import subprocess
import threading

import jtc

UNKNOWN_GUID = "0" * 32


class FastddsEndpoints:
    def __init__(self, domain, action):
        self.bridge = subprocess.Popen(
            [os.environ["FASTDDS_BRIDGE"], str(domain)],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, bufsize=1)
        self.lock = threading.Lock()
        self.queues = collections.defaultdict(collections.deque)
        base = action.lstrip("/") + "/_action/"
        for name, (request, response) in jtc.SERVICES.items():
            self.send(f"reader {name} rq/{base}{name}Request {request.__idl_typename__} service")
            self.send(f"writer {name} rr/{base}{name}Reply {response.__idl_typename__} service")
        self.send(f"writer feedback rt/{base}feedback {jtc.FeedbackMessage.__idl_typename__} service")
        self.send(f"writer status rt/{base}status {jtc.GoalStatusArray.__idl_typename__} status")
        self.send(f"writer states rt/joint_states {jtc.JointState.__idl_typename__} sensor")
        self.send("start")
        assert self.bridge.stdout.readline().strip() == "ready"
        threading.Thread(target=self.read, daemon=True).start()

    def send(self, line):
        self.bridge.stdin.write(line + "\n")
        self.bridge.stdin.flush()

    def read(self):
        for line in self.bridge.stdout:
            words = line.split()
            if len(words) == 7 and words[0] == "sample":
                _, name, data, guid, seq, related_guid, _related_seq = words
                # rmw_fastrtps: the client's reply reader, where it named one.
                writer = related_guid if related_guid != UNKNOWN_GUID else guid
                with self.lock:
                    self.queues[name].append(((writer, int(seq)), bytes.fromhex(data)))

    def take(self, service):
        with self.lock:
            got = list(self.queues[service])
            self.queues[service].clear()
        request = jtc.SERVICES[service][0]
        return [(rid, request.deserialize(data)) for rid, data in got]

    def reply(self, service, rid, response):
        self.send(f"write {service} {response.serialize().hex()} {rid[0]} {rid[1]}")

    def feedback(self, m):
        self.send(f"write feedback {m.serialize().hex()}")

    def states(self, m):
        self.send(f"write states {m.serialize().hex()}")


def main():
    args = jtc.arguments()
    c = jtc.controller(args)
    endpoints = FastddsEndpoints(args.domain, args.action)
    jtc.serve(endpoints, c, args.record)
    endpoints.bridge.stdin.close()
    endpoints.bridge.wait()


if __name__ == "__main__":
    main()
