#!/usr/bin/env bash
# Benchmark: our multi-output gradient boosting against scikit-learn on the
# same train.csv / test.csv. Not run by CI (it installs scikit-learn from PyPI
# into a virtual environment under target/).
#
#   bench/adapter_vs_sklearn.sh [DATA_DIR]
#
# Without DATA_DIR it collects 10,000 samples (no frames) into
# target/bench-data first. Prints both fit times, their ratio and both test
# MAEs per joint.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
data=${1:-target/bench-data}
venv=target/bench-venv
cargo build --release -q -p physical-agent
bin=target/release/physical-agent
if [[ ! -f $data/train.csv ]]; then
  "$bin" adapter collect --samples 10000 --no-frames --out "$data"
fi
if [[ ! -x $venv/bin/python ]]; then
  python3 -m venv "$venv"
  "$venv/bin/pip" install -q scikit-learn pandas numpy
fi
"$bin" adapter train --data "$data" --out target/bench-model/model.json > /dev/null
joints=$(python3 -c "import json;print(','.join(json.load(open('$data/collection.json'))['joints']))")
"$venv/bin/python" bench/sklearn_adapter.py "$data" "$joints" > target/bench-sklearn.json
python3 - target/bench-model/metrics.json target/bench-sklearn.json <<'PY'
import json, sys
ours = json.load(open(sys.argv[1]))
ref = json.load(open(sys.argv[2]))
print(f"{'joint':<22} {'ours MAE':>9} {'sklearn MAE':>12}")
for j in ours["joints"]:
    print(f"{j['joint']:<22} {j['mae']:>9.4f} {ref['mae'][j['joint']]:>12.4f}  {j['unit']}")
ours_mean = sum(j["mae"] for j in ours["joints"]) / len(ours["joints"])
ref_mean = sum(ref["mae"].values()) / len(ref["mae"])
print(f"{'mean':<22} {ours_mean:>9.4f} {ref_mean:>12.4f}")
print(f"fit time: ours {ours['fit_time_s']:.2f} s, scikit-learn {ref['fit_time_s']:.2f} s, "
      f"ratio {ref['fit_time_s'] / ours['fit_time_s']:.1f}x")
PY
