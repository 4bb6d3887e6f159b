#!/usr/bin/env bash
# Installs the parsing stack Foxglove uses (pinned in package-lock.json) for check_bag.mjs
# into a cache folder: $1, else $MUSCLE_ROS_JS_CACHE, else <repo>/.cache/js.  Idempotent:
# nothing is done when the folder already holds this exact lock file's install.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
dest="${1:-${MUSCLE_ROS_JS_CACHE:-$here/../../.cache/js}}"
mkdir -p "$dest"
if [ -d "$dest/node_modules" ] && cmp -s "$here/package-lock.json" "$dest/package-lock.json"; then
  exit 0
fi
cp "$here/package.json" "$here/package-lock.json" "$dest/"
# --ignore-scripts: no install scripts are needed (protobufjs' postinstall only prints a notice)
npm ci --prefix "$dest" --no-audit --no-fund --ignore-scripts --loglevel=error
