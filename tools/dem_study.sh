#!/usr/bin/env bash
# The published pure-DEM study (docs/model.md section 1): stress-strain curves for strain rates
# 0.1, 1, 10, 50, 100 and 1000 1/s with breakable aggregate factors 2, 5 and 10, with the
# calibrated micro-parameters of scenes/dry_100.toml (studies/fig3_rate_factor.toml is the
# same study as a sweep file, with a measured DIF reference). Results: OUT/sweep/results.md, results.csv,
# dif_vs_rate.png, strength_vs_rate.png and one replayable run directory per point.
#
# Usage: tools/dem_study.sh [--full] [--rates "10 50 100"] [--factors "2 5 10"] [--out DIR]
#   default: reduced 20 x 20 mm specimen (aggregates 1-4 mm); --full: the 50 x 50 mm reference.
#   Low rates are expensive in explicit DEM: on the reduced specimen 1 1/s takes minutes and
#   0.1 1/s tens of minutes per run; runs already done are kept (an interrupted study continues).
set -euo pipefail
cd "$(dirname "$0")/.."
full=0; rates="0.1 1 10 50 100 1000"; factors="2 5 10"; out=study
while [ $# -gt 0 ]; do
  case "$1" in
    --full) full=1; shift ;;
    --rates) rates="$2"; shift 2 ;;
    --factors) factors="$2"; shift 2 ;;
    --out) out="$2"; shift 2 ;;
    *) echo "unknown option $1" >&2; exit 2 ;;
  esac
done
cargo build --release --quiet
mkdir -p "$out"
base="$out/base.toml"
if [ "$full" = 1 ]; then
  cp scenes/dry_100.toml "$base"
else
  sed -e 's/^width = 0.05/width = 0.02/' -e 's/^height = 0.05/height = 0.02/' \
      -e 's/^diameter_max = 8.0e-3/diameter_max = 4.0e-3/' scenes/dry_100.toml > "$base"
fi
# after the peak the run ends at 70 % of it; low rates need a smaller strain budget
sed -i 's/^max_strain = 0.03/max_strain = 0.02/' "$base"
sed -i 's/^pictures = .*//' "$base"
list() { echo "$1" | tr ' ' '\n' | sed '/^$/d' | paste -sd, -; }
cat > "$out/sweep.toml" <<TOML
scene = "base.toml"
"loading.strain_rate" = [$(list "$rates")]
"aggregate.strength_factor" = [$(list "$factors")]
[set]
"aggregate.model" = "breakable"
[reference]
strength_mpa = 36.0   # published quasi-static dry strength (DIF reference)
TOML
target/release/mesofrac sweep "$out/sweep.toml" --out "$out/sweep"
