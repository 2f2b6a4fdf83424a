#!/usr/bin/env bash
# Regenerate every golden bundle from its plant file: run after an intended design change,
# review `git diff designs/golden`, and commit the result with the change that caused it.
set -euo pipefail
cd "$(dirname "$0")/../.."
for plant in designs/*.yaml; do
  name=$(basename "$plant" .yaml)
  cpsdesign synth "$plant" -o "designs/golden/$name" --force -q
  echo "designs/golden/$name"
done
