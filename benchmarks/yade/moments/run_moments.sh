#!/bin/sh
# Regenerate the YADE moment-law runs in data/ (one YADE process at a time, one thread).
# Run from benchmarks/yade/moments:  sh run_moments.sh   (YADE 2023.02a, Debian package "yade")
set -e
Y="yade -n -x -j1"
P=../data/packing.txt
$Y yade_moments.py $P 0.5 2.0 1.0 1 data/yade_moments_ratchet1_ks0.5_kb2_kt1.json
$Y yade_moments.py $P 0.5 2.0 1.0 0 data/yade_moments_ratchet0_ks0.5_kb2_kt1.json
$Y yade_moments.py $P 0.2 20.0 0.0 1 data/yade_moments_ratchet1_ks0.2_kb20_kt0.json
$Y yade_moments.py $P 0.2 0.0 20.0 1 data/yade_moments_ratchet1_ks0.2_kb0_kt20.json
$Y yade_moments.py $P 1.0 20.0 10.0 1 data/yade_moments_ratchet1_ks1.0_kb20_kt10.json
$Y yade_moments.py $P 1.0 20.0 10.0 0 data/yade_moments_ratchet0_ks1.0_kb20_kt10.json
