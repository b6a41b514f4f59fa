#!/usr/bin/env bash
# Fresh Debian 12 machine -> installed dependencies, a Release build, and the study's
# pipeline on the small demo case (examples/demo.toml: 1000 spheres, accelerations
# stated in the file): prepare a PA sample, one cyclic simple shear test, the figures.
# Outputs land in out/demo/ (sample) and out/demo/csr-<CSR>/ (shear), figures in
# out/figures/.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release
cmake --build build --target quicksand
# One thread: 1000 spheres are below the size where a second thread pays, and a busy
# machine stalls OpenMP teams (README, "Threads").
# --overwrite: a second quickstart moves the first one's results into replaced-<k>/
# instead of refusing the folders.
./build/quicksand prepare examples/demo.toml --threads 1 --overwrite "$@"
./build/quicksand shear examples/demo.toml --from out/demo/prepared.h5 --threads 1 --overwrite
./build/quicksand analyze out/demo/csr-0.12
./build/quicksand figures out --out out/figures
echo "outputs: out/demo/ (prepared.h5, PA_stage*.h5, sample.h5), out/demo/csr-0.12/ (series.h5, series.csv, shear_end.h5), out/figures/ (PNG, table2.md)"
