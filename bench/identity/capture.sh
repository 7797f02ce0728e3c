#!/bin/bash
# capture.sh REPO OUTDIR: what a refactor must leave unchanged, captured from the checkout
# REPO (with its .venv): one full Table I trial per test (60 s, the scenario's seed), an
# FMI 3.0 mixed run (test 1 with K, D1, D2, S1, S2 as .fmi3 FMUs) and the
# modelDescriptions of `cfmmr build` and `cfmmr build --fmi 3`. Capture before and after
# a change into two folders, then compare them with compare.py BEFORE AFTER.
set -e
REPO=$1; OUT=$2; C=$REPO/.venv/bin/cfmmr
mkdir -p $OUT
export CFMMR_FMU_DIR=$OUT/fmus
$C build --out $OUT/fmus2 >/dev/null 2>&1
$C build --fmi 3 --out $OUT/fmus3 >/dev/null 2>&1
mkdir -p $OUT/md
for f in $OUT/fmus2/*.fmu $OUT/fmus3/*.fmu; do unzip -p $f modelDescription.xml > $OUT/md/$(basename $f).xml; done
for t in 1 2 3 4 5 6 7; do $C run builtin:table1/test$t --out $OUT/t$t -q >/dev/null 2>&1 || echo "t$t rc=$?"; done
$C run builtin:table1/test1 --out $OUT/fmi3mix -q --set instances.K.fmu=KinematicController.fmi3 --set instances.D1.fmu=DynamicController.fmi3 --set instances.D2.fmu=DynamicController.fmi3 --set instances.S1.fmu=SensorFusion.fmi3 --set instances.S2.fmu=SensorFusion.fmi3 >/dev/null 2>&1 || echo "fmi3mix rc=$?"
echo captured
