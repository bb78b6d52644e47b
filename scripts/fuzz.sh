#!/usr/bin/env bash
# Builds the libFuzzer targets with clang and runs each for the given number of seconds
# (default 60): the TOML network parser from the built-in networks and fuzz/corpus-network, and
# the trajectory.csv reader from fuzz/corpus-trajectory (inputs that once found bugs, and
# typical files), as seed corpora; and the chart script writers from fuzz/corpus-chart (quoting
# characters in titles and labels).
set -euo pipefail
cd "$(dirname "$0")/.."
seconds="${1:-60}"
cmake --preset fuzz > /dev/null
cmake --build --preset fuzz
corpus=$(mktemp -d)
trap 'rm -rf "$corpus"' EXIT
mkdir "$corpus/network" "$corpus/trajectory" "$corpus/chart"
cp networks/*.toml fuzz/corpus-network/* "$corpus/network/"
cp fuzz/corpus-trajectory/* "$corpus/trajectory/"
cp fuzz/corpus-chart/* "$corpus/chart/"
build-fuzz/fuzz/network_spec_fuzz -max_total_time="$seconds" -print_final_stats=1 "$corpus/network"
build-fuzz/fuzz/trajectory_fuzz -max_total_time="$seconds" -print_final_stats=1 \
  "$corpus/trajectory"
build-fuzz/fuzz/chart_script_fuzz -max_total_time="$seconds" -print_final_stats=1 "$corpus/chart"
