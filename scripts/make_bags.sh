#!/bin/bash
# Regenerates bags/ from bags/scenarios/ (worlds first), bit for bit, and
# prints each file's SHA-256 so a change is easy to spot.
set -euo pipefail
cd "$(dirname "$0")/.."
/usr/bin/python3 scripts/make_worlds.py bags/worlds
for scenario in bags/scenarios/*.yaml; do
  name=$(basename "$scenario" .yaml)
  ./flock sim --scenario "$scenario" --out "bags/$name"
done
sha256sum bags/worlds/*.pgm bags/*.bag bags/*.tum bags/*.rendezvous.yaml
du -ch bags/*.bag bags/*.tum bags/*.yaml bags/worlds/* | tail -n 1
