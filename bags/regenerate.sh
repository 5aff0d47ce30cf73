#!/usr/bin/env bash
# Regenerate the sample bags in this folder. The simulator is deterministic: the same code and
# arguments give the same bytes. Run from anywhere; VIBES may point at another `vibes` command.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")"
VIBES="${VIBES:-../.venv/bin/vibes}"
COMMON=(--resolution 640x480 --seed 0 --contrast 0.5)

BAGS=(pattern_sev pattern_vev circle_sev circle_vev stagger_vev)
rm -rf "${BAGS[@]}"
"$VIBES" simulate "${COMMON[@]}" --scene pattern --recording sev --seconds 0.3 pattern_sev
"$VIBES" simulate "${COMMON[@]}" --scene pattern --recording vev --seconds 0.3 pattern_vev
"$VIBES" simulate "${COMMON[@]}" --scene circle --recording sev --seconds 1.0 \
    --scene-frequency 12.6 circle_sev
"$VIBES" simulate "${COMMON[@]}" --scene circle --recording vev --seconds 1.0 \
    --scene-frequency 12.6 circle_vev
"$VIBES" simulate "${COMMON[@]}" --scene stagger --recording vev --seconds 0.15 \
    --depth-ratio 0.5 stagger_vev
du -sh "${BAGS[@]}"
