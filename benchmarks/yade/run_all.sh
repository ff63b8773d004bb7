#!/bin/sh
# Regenerate every YADE result in data/ (one YADE process at a time, one thread).
# Run from benchmarks/yade:  sh run_all.sh   (YADE 2023.02a, Debian package "yade")
set -e
Y="yade -n -x -j1"
[ -f data/packing.txt ] || $Y yade_packing.py data/packing.txt 14 1
[ -f data/packing_wide.txt ] || $Y yade_packing.py data/packing_wide.txt 20 1 1.25 0.6
for law in cpm cohfrict; do
  for r in 1 0; do
    for ks in 0.2 1.0; do
      $Y yade_stiffness.py data/packing.txt $law $ks $r data/yade_${law}_ratchet${r}_ks${ks}.json
    done
  done
done
# strain amplitude and detection factor
$Y yade_stiffness.py data/packing.txt cpm 0.2 1 data/yade_cpm_ratchet1_ks0.2_eps1e-4.json 1.5 1e-4
for ks in 0.2 1.0; do
  $Y yade_stiffness.py data/packing.txt cpm $ks 1 data/yade_cpm_ratchet1_ks${ks}_f1.2.json 1.2
done
# radii 0.5..2.0
for ks in 0.2 1.0; do
  for law in cpm cohfrict; do
    $Y yade_stiffness.py data/packing_wide.txt $law $ks 1 data/yade_${law}_ratchet1_ks${ks}_wide.json
  done
done
