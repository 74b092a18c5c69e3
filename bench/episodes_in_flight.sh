#!/usr/bin/env bash
# Benchmark: episodes per second of an experiment whose episodes mostly
# wait (a world model that takes 5 s a video, as a hosted one does), with
# as many episodes in flight as CPU threads (the default) against 16 in
# flight, in one run on the same grid. Not run by CI.
#
#   bench/episodes_in_flight.sh [EPISODES] [LATENCY_S]
#
# EPISODES (default 16) seeds of push_cube, method single; the adapter is
# trained once into target/bench-flight-data first.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
episodes=${1:-16}
latency=${2:-5}
data=target/bench-flight-data
# BIN: a release binary built already (else it is built here).
bin=${BIN:-}
if [[ -z $bin ]]; then
  cargo build --release -q -p physical-agent
  bin=target/release/physical-agent
fi
run() {
  local out=target/bench-flight-$1
  rm -rf "$out"
  local start end
  start=$(date +%s.%N)
  "$bin" eval exp1 --tasks push_cube --methods single --episodes "$episodes" \
    --world-model-latency "$latency" --data "$data" --adapter-samples 2000 \
    --out "$out" ${2:+--concurrency $2} > /dev/null 2>&1
  end=$(date +%s.%N)
  python3 -c "print(f'{$episodes / ($end - $start):.3f}')"
}
# Train the adapter outside the timed runs.
"$bin" eval exp1 --tasks push_cube --methods single --episodes 1 --data "$data" \
  --adapter-samples 2000 --out target/bench-flight-warm > /dev/null 2>&1
threads=$(nproc)
default=$(run default)
sixteen=$(run sixteen 16)
echo "push_cube x $episodes, single, world-model latency $latency s, $threads CPU threads"
echo "episodes/s, $threads in flight (default): $default"
echo "episodes/s, 16 in flight:          $sixteen"
python3 -c "print(f'ratio: {$sixteen / $default:.2f}x')"
