#!/usr/bin/env bash
# The whole corridor pipeline on sample-data: fleet logs → deceleration statistics → corridor →
# forward simulation → optimisers. Outputs under out/ (or $1). Uses the debug build.
set -euo pipefail
cd "$(dirname "$0")"
OUT=${1:-out}
# --workspace: the same feature set as `cargo test --workspace`, so nothing is built twice.
cargo build --workspace --locked --bin corridor
C=./target/debug/corridor
CYCLE=sample-data/cycles/vecto/UrbanDelivery.vdri

echo "== 1. deceleration statistics from the recorded heavy-duty cycles (Parquet fleet logs)"
$C stats sample-data/fleet/parquet --out "$OUT/stats"
echo "== 2. the same logs as MCAP (ROS 2 CDR) give the same table"
$C stats sample-data/fleet/mcap-cdr --out "$OUT/stats-mcap-cdr" --quiet
echo "== 3. corridor of the VECTO Urban Delivery cycle (v∆ = 4 km/h, nΣ = 1)"
$C corridor --cycle $CYCLE --stats "$OUT/stats/deceleration_stats.parquet" --vehicle thesis-ch4 --dv 4 --nsigma 1 --out "$OUT/corridor"
echo "== 4. reference driver on Urban Delivery, chapter 5 truck"
$C simulate --cycle $CYCLE --vehicle thesis-ch5 --out "$OUT/simulate"
echo "== 5. look-ahead highway controller on the AAC2016 road, 25 t"
$C optimize highway --mass-kg 25000 --out "$OUT/highway"
STATS=sample-data/stats/deceleration_stats.parquet
# Exit 3 means "ran, but some result is not fully solved" (the status column says which); go on.
allow_partial() { "$@" || { rc=$?; if [ $rc -eq 3 ]; then echo "   (exit 3: some rows are not 'solved', see the savings.md above)"; else exit $rc; fi; }; }
echo "== 6. fuel-optimal speed, gear and neutral by DP, thesis table 5.2 on Urban Delivery (committed statistics of all 17 hd-time cycles, as in the README)"
$C optimize dp --cycle $CYCLE --stats $STATS --vehicle thesis-ch5 --out "$OUT/dp"
echo "== 7. energy-optimal speed by PMP, two corridors and the benchmark"
allow_partial $C optimize pmp --cycle $CYCLE --stats $STATS --vehicle thesis-ch4 --grid dv=1,4:nsigma=1 --out "$OUT/pmp"
echo "== 8. MPC closed loop, 500 m and 1000 m horizons"
$C optimize mpc --cycle $CYCLE --stats $STATS --vehicle thesis-ch4 --horizons 500,1000 --out "$OUT/mpc"
echo "outputs in $OUT/"
