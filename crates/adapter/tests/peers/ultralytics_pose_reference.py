"""Makes the reference outputs that crates/adapter/tests/ultralytics_pose.rs
checks the ONNX pose detector against: Ultralytics' own exports of small
pose models trained on a collection's `adapter export`, and its own
predictor's keypoints on frames of several sizes.

Not run by the tests (it needs torch and ultralytics); run by hand to
remake the files, from the repository root:

    pip install "ultralytics>=8.4" onnx onnxruntime onnxslim
    physical-agent adapter collect --samples 600 --no-markers --out /tmp/coll
    physical-agent adapter export --collection /tmp/coll --out /tmp/ds
    python crates/adapter/tests/peers/ultralytics_pose_reference.py /tmp/ds OUT_DIR

It trains two tiny models from Ultralytics' YAMLs (YOLO11 and YOLO26 pose,
width scaled to 1/8 so the files stay small), exports each in the forms a
user makes (fixed, dynamic, with NMS inside, opset 12, YOLO26's end-to-end
head), writes frames of
384 x 384, 640 x 640, 1024 x 768 and 1280 x 720 px and `reference.json`.
"""

import json
import shutil
import sys
from pathlib import Path

import cv2
import numpy as np
import ultralytics
from ultralytics import YOLO

DATA, OUT = Path(sys.argv[1]), Path(sys.argv[2])
EPOCHS = int(sys.argv[3]) if len(sys.argv) > 3 else 30
IMGSZ = 384
OUT.mkdir(parents=True, exist_ok=True)
CFG = Path(ultralytics.__file__).parent / "cfg" / "models"
BACKGROUND = (50, 42, 38)  # the simulator's background, BGR


def tiny_yaml(family: str) -> Path:
    """Ultralytics' pose YAML with its one scale narrowed to 1/8 width."""
    src = CFG / family / f"yolo{family}-pose.yaml"
    lines = []
    for line in src.read_text().splitlines():
        if line.startswith("  n:"):
            line = "  n: [0.33, 0.125, 256]"
        elif line[:4] in ("  s:", "  m:", "  l:", "  x:"):
            continue
        lines.append(line)
    path = OUT / "work" / f"tiny{family}-pose.yaml"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")
    return path


def train(family: str) -> Path:
    """Trains a tiny model, unless WEIGHTS_<family> names one trained already."""
    import os
    if os.environ.get(f"WEIGHTS_{family}"):
        return Path(os.environ[f"WEIGHTS_{family}"])
    model = YOLO(str(tiny_yaml(family)))
    model.train(data=str(DATA / "data.yaml"), epochs=EPOCHS, imgsz=IMGSZ, batch=16, workers=0,
                device="cpu", pretrained=False, amp=False, plots=False, mosaic=0.0, fliplr=0.0,
                project=str(OUT / "work"), name=family, exist_ok=True, seed=0, deterministic=True)
    return OUT / "work" / family / "weights" / "best.pt"


def frames() -> dict:
    """Validation frames at the sizes the issue names, made from 384 px renders."""
    names = sorted((DATA / "images" / "val").glob("*.png"))[:3]
    out = {}
    for i, name in enumerate(names):
        img = cv2.imread(str(name))
        sized = {
            "384x384": img,
            "640x640": cv2.resize(img, (640, 640), interpolation=cv2.INTER_CUBIC),
        }
        for w, h in ((1024, 768), (1280, 720)):
            inner = cv2.resize(img, (h, h), interpolation=cv2.INTER_CUBIC)
            canvas = np.full((h, w, 3), BACKGROUND, np.uint8)
            x0 = (w - h) // 2 + (37 if i % 2 else -41)  # the robot off centre
            canvas[:, x0:x0 + h] = inner
            sized[f"{w}x{h}"] = canvas
        for size, frame in sized.items():
            file = f"frame{i}_{size}.png"
            cv2.imwrite(str(OUT / file), frame)
            out[file] = frame
    return out


def main():
    exports = {}
    import os
    for family in os.environ.get("FAMILIES", "11,26").split(","):
        weights = train(family)
        forms = {"fixed": {}, "dynamic": {"dynamic": True}}
        if family == "11":
            forms.update({"nms": {"nms": True}, "opset12": {"opset": 12},
                          "nms_dynamic": {"nms": True, "dynamic": True}})
        else:
            # YOLO26's end-to-end head, [1, 300, 6 + 3K]: Ultralytics 8.4
            # exports it when NMS is turned off explicitly.
            forms.update({"end2end": {"nms": False}, "end2end_dynamic": {"nms": False, "dynamic": True}})
        for form, args in forms.items():
            path = Path(YOLO(str(weights)).export(format="onnx", imgsz=IMGSZ, simplify=True, **args))
            dest = OUT / f"yolo{family}_{form}.onnx"
            shutil.copy(path, dest)
            exports[dest.name] = args
    shown = frames()
    reference = {"ultralytics": ultralytics.__version__, "models": {}}
    for model_file, args in exports.items():
        model = YOLO(str(OUT / model_file), task="pose")
        per_frame = {}
        for file, frame in shown.items():
            result = model.predict(frame, verbose=False)[0]
            entry = {"detections": len(result.boxes), "input": list(result.orig_shape)}
            if len(result.boxes):
                # Ultralytics zeroes keypoints under 0.5: those are missing.
                xy = result.keypoints.xy[0].tolist()
                conf = result.keypoints.conf[0].tolist() if result.keypoints.conf is not None else [1.0] * len(xy)
                entry["keypoints"] = [p if c >= 0.5 else None for p, c in zip(xy, conf)]
                entry["box"] = result.boxes.xyxy[0].tolist()
            per_frame[file] = entry
        reference["models"][model_file] = {"export": args, "frames": per_frame}
    (OUT / "reference.json").write_text(json.dumps(reference, indent=1))
    shutil.rmtree(OUT / "work", ignore_errors=True)


main()
