#!/usr/bin/env bash
# Benchmark: how fast an experiment's episodes go on one machine, in one
# run, two comparisons on the same grids. Not run by CI.
#
#   bench/sweeps.sh [TASKS] [EPISODES] [LATENCY_S]
#
# 1. --record full against --record minimal (the experiments' default):
#    TASKS (default: the rlbench2 suite, exp1's default) x EPISODES
#    (default 1) x methods single and iterative, no injected latency.
# 2. Episodes in flight: push_cube x 16 seeds, method single, with a world
#    model that takes LATENCY_S (default 5) a video as a hosted one does,
#    one episode per CPU thread (the default) against --concurrency 16.
#
# The adapter is trained once into target/bench-sweeps-data first.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
tasks=${1:-rlbench2}
episodes=${2:-1}
latency=${3:-5}
data=target/bench-sweeps-data
# BIN: a release binary built already (else it is built here).
bin=${BIN:-}
if [[ -z $bin ]]; then
  cargo build --release -q -p physical-agent
  bin=target/release/physical-agent
fi
# Prints episodes per second of one experiment run; its flags follow the name.
rate() {
  local name=$1
  shift
  local out=target/bench-sweeps-$name
  rm -rf "$out"
  local start end count
  start=$(date +%s.%N)
  "$bin" eval exp1 --data "$data" --adapter-samples 2000 --out "$out" "$@" > /dev/null 2>&1
  end=$(date +%s.%N)
  count=$(ls "$out/episodes" | wc -l)
  python3 -c "print(f'{$count / ($end - $start):.3f}')"
}
# Train the adapter outside the timed runs.
"$bin" eval exp1 --tasks push_cube --methods single --episodes 1 --data "$data" \
  --adapter-samples 2000 --out target/bench-sweeps-warm > /dev/null 2>&1
threads=$(nproc)

full=$(rate full --tasks "$tasks" --episodes "$episodes" --record full)
minimal=$(rate minimal --tasks "$tasks" --episodes "$episodes" --record minimal)
echo "1. $tasks x $episodes episode(s) x single,iterative, $threads CPU threads"
echo "   episodes/s, --record full:    $full"
echo "   episodes/s, --record minimal: $minimal"
python3 -c "print(f'   ratio: {$minimal / $full:.2f}x')"

flight=(--tasks push_cube --methods single --episodes 16 --world-model-latency "$latency")
default=$(rate default "${flight[@]}")
sixteen=$(rate sixteen "${flight[@]}" --concurrency 16)
echo "2. push_cube x 16, single, world-model latency $latency s, $threads CPU threads"
echo "   episodes/s, $threads in flight (default): $default"
echo "   episodes/s, 16 in flight:          $sixteen"
python3 -c "print(f'   ratio: {$sixteen / $default:.2f}x')"
