#!/usr/bin/env bash
# Installs what the tests need beyond cargo: headless Chromium (the HTML report test) and
# usd-core (pxr.UsdValidation, the Facade's USD test). Safe to run again.
set -euo pipefail
if ! command -v chromium >/dev/null 2>&1; then
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null
fi
python3 -c "from pxr import UsdValidation" 2>/dev/null || python3 -m pip install --quiet --disable-pip-version-check usd-core
chromium --version
python3 -c "from pxr import Usd; print('usd-core', Usd.GetVersion())"
