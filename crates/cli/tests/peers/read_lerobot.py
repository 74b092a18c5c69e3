"""Reads a LeRobotDataset (v3.0 layout) with pyarrow, and its videos with
PyAV (FFmpeg) where it is installed, independently of the code that wrote
it; prints what it found as one JSON object.

    python3 read_lerobot.py DATASET
"""

import json
import pathlib
import sys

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
            "timestamps_ok": all(
                abs(t - f / info["fps"]) < 1e-4
                for t, f in zip(rows["timestamp"], rows["frame_index"])
            ),
            "index_ok": rows["index"] == list(range(data.num_rows)),
            "stats_keys": sorted(stats.keys()),
            "video_keys": video_keys,
            "video_shapes": [info["features"][k]["shape"] for k in video_keys],
            "videos": videos,
        }
    )
)
