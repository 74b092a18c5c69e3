"""Checks the Rust letterbox's resize against OpenCV's own: for each case in
DIR/cases.json, cv2.resize(source, size, interpolation=cv2.INTER_LINEAR)
must equal the Rust output to the bit. Prints one line per case and exits 1
on any difference. Run by crates/adapter/tests/opencv_resize.rs."""

import json
import sys
from pathlib import Path

import cv2
import numpy as np

root = Path(sys.argv[1])
failed = 0
for case in json.loads((root / "cases.json").read_text()):
    src = cv2.imread(str(root / case["source"]), cv2.IMREAD_COLOR)
    ours = cv2.imread(str(root / case["resized"]), cv2.IMREAD_COLOR)
    theirs = cv2.resize(src, (case["width"], case["height"]), interpolation=cv2.INTER_LINEAR)
    diff = np.abs(theirs.astype(int) - ours.astype(int))
    print(f"{case['source']} -> {case['width']}x{case['height']}: {int((diff > 0).sum())} values differ, max {int(diff.max())}")
    failed += int(diff.max() > 0)
print(f"opencv {cv2.__version__}")
sys.exit(1 if failed else 0)
