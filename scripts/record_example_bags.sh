#!/usr/bin/env bash
# Record the example bags (issue 5): bags/healthy_sweep and bags/mid10_sweep.
#
# Each is one sweep of the full node set (python -m bifmorph_nodes.tools.launcher)
# with the recorder writing into bags/<name>; the run is stopped (SIGTERM to
# the launcher, which stops every node cleanly so the recorder finishes and
# indexes the bag) once the scheduler reports the sweep finished and the
# detector has had SETTLE_S seconds to publish its estimate. The plant's
# full deflection shape is left out to keep the bags small (a few MB). The
# launcher makes the plant's sample 0 wait for the recorder (so a bag holds the
# run from step 0) and stops the plant before the others (so it ends with the
# last sample's answer); every header is on the plant's /clock.
#
# One line re-records both (after `make setup`): scripts/record_example_bags.sh
#
# Environment: B_VALUES (YAML list, default "[0.0]"), PERIOD (the plant's
# control period, default 0.001: half the samples of the default 0.0005),
# TIMEOUT_S (per bag, default 1200), SETTLE_S (default 10), BAG_DIR (default
# <repo>/bags).
# Needs `make setup`. Usage: scripts/record_example_bags.sh [healthy|mid10 ...]
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# shellcheck disable=SC1091
source "$ROOT/scripts/env.sh"
B_VALUES="${B_VALUES:-[0.0]}"
PERIOD="${PERIOD:-0.001}"
TIMEOUT_S="${TIMEOUT_S:-1200}"
SETTLE_S="${SETTLE_S:-10}"
BAG_DIR="${BAG_DIR:-$ROOT/bags}"
EXCLUDE='/rosout|/parameter_events|.*/plant/shape'

record() {  # record SCENARIO NAME
    local scenario=$1 name=$2 log pid deadline
    mkdir -p "$BAG_DIR"
    rm -rf "${BAG_DIR:?}/$name"
    log="$BAG_DIR/.$name.launch.log"
    echo "[record_example_bags] $name: scenario $scenario, b = $B_VALUES (log: $log)"
    python -m bifmorph_nodes.tools.launcher --scenario "$scenario" --without monitor \
        -p "recorder.output_directory=$BAG_DIR" -p "recorder.bag_name=$name" \
        -p "recorder.exclude=$EXCLUDE" -p "scheduler.b_values=$B_VALUES" \
        -p "plant.control_period=$PERIOD" >"$log" 2>&1 &
    pid=$!
    deadline=$((SECONDS + TIMEOUT_S))
    until grep -q "sweep finished" "$log"; do
        if ! kill -0 "$pid" 2>/dev/null; then
            echo "[record_example_bags] $name: the node set exited early; see $log" >&2
            return 1
        fi
        if ((SECONDS > deadline)); then
            echo "[record_example_bags] $name: no finished sweep after $TIMEOUT_S s" >&2
            kill -TERM "$pid"; wait "$pid" || true
            return 1
        fi
        sleep 1
    done
    sleep "$SETTLE_S"
    kill -TERM "$pid"   # the launcher stops every node with SIGINT, then waits
    wait "$pid" || true
    bifmorph bag info "$BAG_DIR/$name"
    bifmorph bag analyze "$BAG_DIR/$name" || echo "[record_example_bags] $name: analyze exit $?"
}

scenarios=("$@")
((${#scenarios[@]})) || scenarios=(healthy mid10)
for scenario in "${scenarios[@]}"; do
    record "$scenario" "${scenario}_sweep"
done
