#!/usr/bin/env bash
# The soak benchmark (issue #8): the built-in graph with pr2sim scanning free at 10 scans/s for
# 10 minutes, a line of figures every 30 s (messages per stage, scans never answered, the
# decision cycle's percentiles, each process's memory and CPU), the verdict at the end, and
# everything as JSON. Arguments go on to `vantage soak` (e.g. --duration 60 --rate 5).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --workspace
mkdir -p runs
target/release/vantage soak --rate 10 --duration 600 --window 30 --json runs/soak.json "$@"
