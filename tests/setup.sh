#!/usr/bin/env bash
# Installs what the tests need beyond cargo: headless Chromium (the HTML report test),
# usd-core (pxr.UsdValidation, the Facade's USD test), flip-evaluator (NVIDIA's reference
# FLIP, which report::flip's test compares against), openjd-cli (the OpenJD export's test)
# and Slurm with munge, and starts a real two-node Slurm cluster on this machine
# (tests/slurm/cluster.sh; the Slurm executor's tests). Needs root. Safe to run again.
set -euo pipefail
if ! command -v chromium >/dev/null 2>&1; then
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null
fi
python3 -c "from pxr import UsdValidation" 2>/dev/null || python3 -m pip install --quiet --disable-pip-version-check usd-core
python3 -c "import flip_evaluator" 2>/dev/null || python3 -m pip install --quiet --disable-pip-version-check flip-evaluator
command -v openjd >/dev/null 2>&1 || python3 -m pip install --quiet --disable-pip-version-check openjd-cli==0.8.0
bash "$(dirname "$0")/slurm/cluster.sh" install
bash "$(dirname "$0")/slurm/cluster.sh" start
chromium --version
python3 -c "from pxr import Usd; print('usd-core', Usd.GetVersion())"
python3 -c "import flip_evaluator, importlib.metadata as m; print('flip-evaluator', m.version('flip-evaluator'))"
openjd --version 2>/dev/null || python3 -m pip show openjd-cli | head -2
sinfo --version
