#!/usr/bin/env bash
# The station's real-browser test: installs Debian's Chromium and
# chromedriver if missing (as root, like CI), then runs the ignored
# WebDriver test. Run from anywhere: `bash crates/rhvm-station/ci/browser-test.sh`.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/../../.."
if ! command -v chromium >/dev/null || ! command -v chromedriver >/dev/null; then
    export DEBIAN_FRONTEND=noninteractive
    apt-get update
    apt-get install -y --no-install-recommends chromium chromium-driver
fi
chromium --version
# --workspace: the same feature set as the test step after it, so nothing is built twice.
cargo test --workspace --test browser -- --ignored --nocapture
