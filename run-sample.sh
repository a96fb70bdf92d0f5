#!/usr/bin/env bash
# The whole corridor pipeline on sample-data: fleet logs → deceleration statistics → corridor →
# forward simulation → optimisers. Outputs under out/ (or $1). Uses the debug build.
set -euo pipefail
cd "$(dirname "$0")"
OUT=${1:-out}
cargo build -p corridor-pipeline --bin corridor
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
echo "outputs in $OUT/"
