"""A Ray cluster of two nodes on this machine, for the tests: a head (1 CPU,
its dashboard with the Job Submission API on the port given) and a worker
node (2 CPUs and the custom resource `pa_worker`), with Ray's own
`ray.cluster_utils.Cluster`. Everything listens on 127.0.0.1 (the test sets
RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0, without which Ray binds the machine's
outward address). Prints "ready" once both nodes are up, and shuts the
cluster down when its standard input closes. The test points RAY_TMPDIR at
its own folder; Ray writes the cluster's address into `$RAY_TMPDIR/ray`
whatever `temp_dir` says, and does not make that folder itself.

    python3 ray_cluster.py DASHBOARD_PORT TEMP_DIR
"""

import os
import sys

from ray._common.utils import get_default_ray_temp_dir
from ray.cluster_utils import Cluster

port, temp_dir = int(sys.argv[1]), sys.argv[2]
os.makedirs(get_default_ray_temp_dir(), exist_ok=True)
cluster = Cluster(
    initialize_head=True,
    head_node_args={
        "num_cpus": 1,
        "include_dashboard": True,
        "dashboard_host": "127.0.0.1",
        "dashboard_port": port,
        "node_ip_address": "127.0.0.1",
        "temp_dir": temp_dir,
    },
)
cluster.add_node(num_cpus=2, resources={"pa_worker": 2}, node_ip_address="127.0.0.1")
cluster.wait_for_nodes()
print("ready", flush=True)
sys.stdin.read()
cluster.shutdown()
