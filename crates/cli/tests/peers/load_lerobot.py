"""Loads a LeRobotDataset with LeRobot's own loader (offline, from its
folder), as a policy's training would, and prints what it gave as one JSON
object: its counts; each episode's first and last frame as LeRobot's
`dataset[i]` gives them (task, episode, frame index, the camera's shape);
and every frame's task as that looks it up (the tasks table's row
task_index), without decoding the video for each.

    python3 load_lerobot.py DATASET
    python3 load_lerobot.py --check    exits 0 when LeRobot can be imported

Needs `pip install "lerobot[dataset]"` (LeRobot 0.7 wants Python 3.12+).
"""

import json
import os
import pathlib
import sys

os.environ.setdefault("HF_HUB_OFFLINE", "1")

from lerobot.datasets.lerobot_dataset import LeRobotDataset  # noqa: E402

if sys.argv[1] == "--check":
    sys.exit(0)

root = pathlib.Path(sys.argv[1])
# PyAV decodes here: torchcodec needs FFmpeg's shared libraries installed.
dataset = LeRobotDataset("physical-agent/export", root=root, video_backend="pyav")
items = []
shapes = set()
for e in dataset.meta.episodes:
    for i in [e["dataset_from_index"], e["dataset_to_index"] - 1]:
        item = dataset[i]
        items.append([item["task"], int(item["episode_index"]), int(item["frame_index"])])
        for key in dataset.meta.video_keys:
            shapes.add(tuple(item[key].shape))

try:
    from lerobot.datasets.utils import task_name
except ImportError:  # another LeRobot: its lookup, as 0.7's is

    def task_name(tasks, task_index):
        return str(tasks.iloc[int(task_index)].name)


rows = dataset.hf_dataset.with_format(None)
frames = [
    [task_name(dataset.meta.tasks, t), int(e), int(f)]
    for t, e, f in zip(rows["task_index"], rows["episode_index"], rows["frame_index"])
]

try:
    import lerobot

    version = lerobot.__version__
except AttributeError:
    version = None

print(
    json.dumps(
        {
            "lerobot": version,
            "num_episodes": dataset.num_episodes,
            "num_frames": dataset.num_frames,
            "fps": dataset.fps,
            "items": items,
            "frames": frames,
            "image_shapes": sorted(list(s) for s in shapes),
            "stats_keys": {
                k: sorted(v.keys()) for k, v in (dataset.meta.stats or {}).items()
            },
        }
    )
)
