#!/usr/bin/env bash
# workflows/Snakefile gives the cohort.csv that `osteoscale batch` gives: a simulated
# cohort of 5 subjects run both ways, with Snakemake's local executor on 2 cores.
# Usage: snakemake_equivalence.sh OSTEOSCALE SPECIMENS SNAKEFILE WORKDIR
set -euo pipefail
tool=$1 specimens=$2 snakefile=$3 work=$4
rm -rf "$work"
mkdir -p "$work"
cd "$work"
"$tool" simulate cohort --subjects 5 --seed 21 --specimens "$specimens" --output cohort > /dev/null
snakemake --snakefile "$snakefile" --cores 2 --quiet --config template=cohort/template.toml \
  manifest=cohort/manifest.csv output=by-snakemake osteoscale="$tool" render=false
"$tool" batch cohort/template.toml cohort/manifest.csv --output by-batch --no-render > /dev/null
test "$(wc -l < by-snakemake/cohort.csv)" -eq 11  # the header and 5 subjects x 2 bones
if ! diff by-snakemake/cohort.csv by-batch/cohort.csv; then
  echo "FAIL: Snakemake's cohort.csv differs from osteoscale batch's" >&2
  exit 1
fi
# A second Snakemake run has nothing to do. (Its output is kept whole before the grep:
# with pipefail, a grep -q that stops reading early would fail the pipe.)
second=$(snakemake --snakefile "$snakefile" --cores 2 --config template=cohort/template.toml \
  manifest=cohort/manifest.csv output=by-snakemake osteoscale="$tool" render=false 2>&1)
if ! grep -q "Nothing to be done" <<< "$second"; then
  echo "FAIL: a second Snakemake run had work to do:" >&2
  echo "$second" >&2
  exit 1
fi
echo "snakemake and osteoscale batch agree: $(($(wc -l < by-batch/cohort.csv) - 1)) rows"
