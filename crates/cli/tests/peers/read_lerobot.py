"""Reads a LeRobotDataset (v3.0 layout) with pyarrow and pandas, and its
videos with PyAV (FFmpeg) where it is installed, independently of the code
that wrote it; prints what it found as one JSON object.

The tasks table is read as LeRobot reads it (`pd.read_parquet`, the task
text the DataFrame's index, a row per task_index in order), and the
statistics are checked as LeRobot's `compute_stats` writes them: every
feature's min, max, mean, std, count and quantiles q01..q99.

    python3 read_lerobot.py DATASET
"""

import json
import pathlib
import sys

import numpy as np
import pandas as pd
import pyarrow.parquet as pq

root = pathlib.Path(sys.argv[1])
info = json.loads((root / "meta" / "info.json").read_text())
stats = json.loads((root / "meta" / "stats.json").read_text())
data = pq.read_table(sorted((root / "data").glob("chunk-*/file-*.parquet"))[0])
episodes = pq.read_table(root / "meta" / "episodes" / "chunk-000" / "file-000.parquet")
tasks = pq.read_table(root / "meta" / "tasks.parquet")

video_keys = [k for k, f in info["features"].items() if f["dtype"] == "video"]
rows = data.to_pydict()
per_episode = {}
for e in rows["episode_index"]:
    per_episode[e] = per_episode.get(e, 0) + 1
state_lengths = sorted({len(s) for s in rows["observation.state"]})
action_lengths = sorted({len(a) for a in rows["action"]})

# As LeRobot's load_tasks and task_name: the text of task_index i is the
# index of the table's row i.
task_table = pd.read_parquet(root / "meta" / "tasks.parquet")
task_of = [str(task_table.iloc[i].name) for i in range(len(task_table))]
tasks_in_order = [int(t) for t in task_table["task_index"]] == list(range(len(task_table)))
episode_task = {e["episode_index"]: e["tasks"] for e in episodes.to_pylist()}
frame_tasks = {}
for ep, ti in zip(rows["episode_index"], rows["task_index"]):
    frame_tasks.setdefault(str(ep), set()).add(task_of[ti])
frame_tasks = {k: sorted(v) for k, v in frame_tasks.items()}
frames_whose_task_is_the_episodes = sum(
    1
    for ep, ti in zip(rows["episode_index"], rows["task_index"])
    if [task_of[ti]] == episode_task[ep]
)

STATS = ["min", "max", "mean", "std", "count", "q01", "q10", "q50", "q90", "q99"]
ORDER = ["min", "q01", "q10", "q50", "q90", "q99", "max"]
columns = {
    k: np.array(rows[k], dtype=np.float64)
    for k in ["observation.state", "action", "timestamp", "frame_index",
              "episode_index", "index", "task_index"]
}


def check_stats(key, s):
    """The stat names, each one's shape, whether the quantiles are ordered
    within min and max, and (for the table's columns) whether they are the
    data's (numpy's quantile, by default linear between neighbours)."""
    a = {k: np.array(v, dtype=np.float64) for k, v in s.items()}
    ordered = all(
        bool(np.all(a[lo] <= a[hi] + 1e-9)) for lo, hi in zip(ORDER, ORDER[1:])
    ) if all(k in a for k in ORDER) else False
    out = {
        "keys": sorted(s.keys()),
        "shapes": {k: list(v.shape) for k, v in a.items()},
        "ordered": ordered,
    }
    if key in columns:
        data = columns[key]
        if data.ndim == 1:
            data = data[:, None]
        want = {"min": data.min(0), "max": data.max(0), "mean": data.mean(0),
                "std": data.std(0)}
        for q in STATS[5:]:
            want[q] = np.quantile(data, int(q[1:]) / 100, axis=0)
        out["match_data"] = all(
            np.allclose(a[k].reshape(-1), v.reshape(-1), rtol=1e-5, atol=1e-6)
            for k, v in want.items()
        ) and int(a["count"][0]) == len(data)
    return out


videos = {}
try:
    import av  # noqa: F401

    for e in episodes.to_pylist():
        key = video_keys[0]
        path = root / info["video_path"].format(
            video_key=key,
            chunk_index=e[f"videos/{key}/chunk_index"],
            file_index=e[f"videos/{key}/file_index"],
        )
        with av.open(str(path)) as container:
            stream = container.streams.video[0]
            frames = sum(1 for _ in container.decode(stream))
            videos[str(e["episode_index"])] = {
                "frames": frames,
                "width": stream.codec_context.width,
                "height": stream.codec_context.height,
                "fps": float(stream.average_rate) if stream.average_rate else None,
            }
except ImportError:
    videos = None

print(
    json.dumps(
        {
            "codebase_version": info["codebase_version"],
            "fps": info["fps"],
            "total_episodes": info["total_episodes"],
            "total_frames": info["total_frames"],
            "data_columns": data.column_names,
            "data_types": {f.name: str(f.type) for f in data.schema},
            "rows": data.num_rows,
            "state_lengths": state_lengths,
            "action_lengths": action_lengths,
            "state_names": info["features"]["observation.state"]["names"],
            "frames_per_episode": {str(k): v for k, v in sorted(per_episode.items())},
            "episode_lengths": {
                str(e["episode_index"]): e["length"] for e in episodes.to_pylist()
            },
            "episode_ranges": {
                str(e["episode_index"]): [e["dataset_from_index"], e["dataset_to_index"]]
                for e in episodes.to_pylist()
            },
            "episode_tasks": [e["tasks"] for e in episodes.to_pylist()],
            "tasks": tasks.to_pydict(),
            "task_table_index": [str(t) for t in task_table.index],
            "task_table_columns": list(task_table.columns),
            "tasks_in_order": tasks_in_order,
            "frame_tasks": frame_tasks,
            "frames_whose_task_is_the_episodes": frames_whose_task_is_the_episodes,
            "timestamps_ok": all(
                abs(t - f / info["fps"]) < 1e-4
                for t, f in zip(rows["timestamp"], rows["frame_index"])
            ),
            "index_ok": rows["index"] == list(range(data.num_rows)),
            "stats_keys": sorted(stats.keys()),
            "feature_keys": sorted(info["features"].keys()),
            "stats": {k: check_stats(k, v) for k, v in stats.items()},
            "video_keys": video_keys,
            "video_shapes": [info["features"][k]["shape"] for k in video_keys],
            "videos": videos,
        }
    )
)
