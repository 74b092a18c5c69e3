"""Prints each dependency whose features differ between the default test
build and one with FEATURES (`.ci/run` passes its own), host side
(proc-macros, build scripts) and target side apart, from `cargo tree`;
exits 1 if any does. An entry it names belongs in
`crates/workspace-hack/Cargo.toml`.

    python3 crates/workspace-hack/feature-gap.py FEATURES
"""

import re
import subprocess
import sys

OURS = re.compile(r"^(pa-[a-z-]+|physical-agent) ")


def features_by_side(features):
    """{(side, "name vX"): set of features} for one `cargo tree` run."""
    cmd = ["cargo", "tree", "--workspace", "-e", "normal,build,dev",
           "-f", "{p} {f}", "--prefix", "depth"]
    if features:
        cmd += ["--features", features]
    out = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
    found, stack = {}, []  # stack: (depth, on the host side)
    for line in out.splitlines():
        m = re.match(r"^(\d+)(.*)$", line)
        if not m:
            continue
        depth, rest = int(m.group(1)), m.group(2).strip()
        while stack and stack[-1][0] >= depth:
            stack.pop()
        parent_host = stack[-1][1] if stack else False
        if rest.startswith("["):  # [build-dependencies] or [dev-dependencies]
            stack.append((depth, parent_host or rest.startswith("[build")))
            continue
        rest = rest.replace(" (*)", "")
        parts = rest.split(" ")
        host = parent_host or "(proc-macro)" in rest
        feats = parts[-1] if len(parts) > 2 and not parts[-1].startswith("(") else ""
        key = ("host" if host else "target", f"{parts[0]} {parts[1]}")
        found.setdefault(key, set()).update(f for f in feats.split(",") if f)
        stack.append((depth, host))
    return found


def main():
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    default, featured = features_by_side(None), features_by_side(sys.argv[1])
    gaps = [
        f"{side} {name}: + {', '.join(sorted(featured[(side, name)] - feats))}"
        for (side, name), feats in sorted(default.items())
        if (side, name) in featured and featured[(side, name)] != feats
        and not OURS.match(name)
    ]
    for gap in gaps:
        print(gap)
    sys.exit(1 if gaps else 0)


if __name__ == "__main__":
    main()
