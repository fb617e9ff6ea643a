#!/usr/bin/env bash
# Installs what the tests need beyond cargo: headless Chromium (the HTML report test),
# usd-core (pxr.UsdValidation, the Facade's USD test) and flip-evaluator (NVIDIA's reference
# FLIP, which report::flip's test compares against). Safe to run again.
set -euo pipefail
if ! command -v chromium >/dev/null 2>&1; then
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null
fi
python3 -c "from pxr import UsdValidation" 2>/dev/null || python3 -m pip install --quiet --disable-pip-version-check usd-core
python3 -c "import flip_evaluator" 2>/dev/null || python3 -m pip install --quiet --disable-pip-version-check flip-evaluator
chromium --version
python3 -c "from pxr import Usd; print('usd-core', Usd.GetVersion())"
python3 -c "import flip_evaluator, importlib.metadata as m; print('flip-evaluator', m.version('flip-evaluator'))"
