#!/usr/bin/env bash
# Fresh Debian 12 machine -> installed dependencies, a Release build, and the default
# scene run (examples/default.toml: 1500 polydisperse spheres settling under gravity
# onto a floor in a periodic box). Outputs land in out/default/.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release
cmake --build build --target quicksand
./build/quicksand run examples/default.toml "$@"
