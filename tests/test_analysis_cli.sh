#!/usr/bin/env bash
# `quicksand analyze` and `quicksand figures` on generated inputs: printed values, JSON,
# exit codes and messages. Usage: test_analysis_cli.sh QUICKSAND FIXTURE_MAKER
# Exit 77 (skipped) only for the figure part when python3/matplotlib are missing.
set -u
qs="$1"; make="$2"
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
fail=0; pass=0
expect() {  # expect NAME WANT_RC PATTERN -- command...
  local name="$1" want="$2" pat="$3"; shift 4
  local out rc
  out=$("$@" 2>&1); rc=$?
  if [ "$rc" != "$want" ] || ! grep -qE -- "$pat" <<<"$out"; then
    echo "FAIL $name (rc=$rc, want $want, pattern '$pat'): $out"; fail=$((fail + 1))
  else
    echo "ok   $name"; pass=$((pass + 1))
  fi
}
"$make" "$tmp" || { echo "FAIL fixtures"; exit 1; }
expect checkpoint 0 "z_m = 6.000 .*N_c = 192" -- "$qs" analyze "$tmp/lattice.h5"
expect checkpoint-fabric 0 "a_c = 0.0000" -- "$qs" analyze "$tmp/lattice.h5"
expect checkpoint-json 0 '"z_m":6,' -- "$qs" analyze "$tmp/lattice.h5" --json
expect write-summary 0 "wrote" -- "$qs" analyze "$tmp/lattice.h5" --write "$tmp/s.h5" --sample X --protocol PA
expect read-summary 0 "sample X \(protocol PA\)" -- "$qs" analyze "$tmp/s.h5"
expect series 0 "N_IL = 2.5000 \(by r_u" -- "$qs" analyze "$tmp/series.h5"
expect series-folder 0 "cycles run: 4.0000" -- "$qs" analyze "$tmp"
expect sample-folder 0 "sample PA-D" -- "$qs" analyze "$tmp/campaign/PA-D"
expect series-stable 0 "cyclic instability: none" -- "$qs" analyze "$tmp/series.h5"
expect series-json 0 '"n_il":2.5' -- "$qs" analyze "$tmp/series.h5" --json
expect series-threshold 0 "not reached" -- "$qs" analyze "$tmp/series.h5" --ru-threshold 1.5 --p-threshold -1
expect bad-emax 2 "e_max .* must exceed e_min" -- "$qs" analyze "$tmp/lattice.h5" --e-max 0.4
expect missing 2 "does not exist" -- "$qs" analyze "$tmp/none.h5"
echo "not hdf5" > "$tmp/x.h5"
expect not-hdf5 2 "neither a checkpoint, a shear series nor a sample summary" -- "$qs" analyze "$tmp/x.h5"
expect write-series 2 "--write applies to checkpoints" -- "$qs" analyze "$tmp/series.h5" --write "$tmp/y.h5"
mkdir -p "$tmp/empty"
expect no-campaign 2 "no sample folder" -- "$qs" figures "$tmp/empty" --out "$tmp/o"
if /usr/bin/python3 -c "import matplotlib, h5py, numpy" 2>/dev/null; then
  expect figures 0 "wrote .*fig5_csr_vs_nil.png" -- "$qs" figures "$tmp/campaign" --out "$tmp/figs"
  for f in fig4_PA-D_n3.png fig5_csr_vs_nil.png fig6_crr_vs_dr.png fig7_crr_vs_fabric.png table2.md table2.csv; do
    [ -s "$tmp/figs/$f" ] || { echo "FAIL figure $f missing"; fail=$((fail + 1)); }
  done
  # A sample folder itself is a campaign of one sample (figures and analyze both take it).
  expect figures-one-sample 0 "wrote .*fig5_csr_vs_nil.png" -- "$qs" figures "$tmp/campaign/PA-D/" --out "$tmp/figs-one"
  # A figure without the data it needs is not drawn, and the command says why.
  mkdir -p "$tmp/nocrr/S" && cp "$tmp/campaign/PA-D/sample.h5" "$tmp/nocrr/S/"
  expect figures-skip-blank 0 "skipped fig6_crr_vs_dr.png: no sample has a CRR" -- "$qs" figures "$tmp/nocrr" --out "$tmp/figs-nocrr"
  for f in fig5_csr_vs_nil.png fig6_crr_vs_dr.png fig7_crr_vs_fabric.png; do
    [ ! -e "$tmp/figs-nocrr/$f" ] || { echo "FAIL blank $f was written"; fail=$((fail + 1)); }
  done
  [ -s "$tmp/figs-nocrr/table2.md" ] || { echo "FAIL table2.md missing without CRRs"; fail=$((fail + 1)); }
  expect no-python 2 "no Python interpreter" -- "$qs" figures "$tmp/campaign" --python /nonexistent/python3
  # An installed binary (PREFIX/bin) runs the figure script installed beside it
  # (PREFIX/share/quicksand), not the source tree's: a stand-in script leaves a mark.
  mkdir -p "$tmp/prefix/bin" "$tmp/prefix/share/quicksand"
  cp "$qs" "$tmp/prefix/bin/quicksand"
  printf 'import sys\nopen(sys.argv[3] + "/installed-script-ran", "w").write("ok")\n' > "$tmp/prefix/share/quicksand/figures.py"
  expect installed-script 0 "" -- "$tmp/prefix/bin/quicksand" figures "$tmp/campaign" --out "$tmp/figs-installed"
  [ -s "$tmp/figs-installed/installed-script-ran" ] && { echo "ok   installed binary finds its figures.py"; pass=$((pass + 1)); } ||
    { echo "FAIL the installed binary did not run PREFIX/share/quicksand/figures.py"; fail=$((fail + 1)); }
else
  echo "skip figures: /usr/bin/python3 cannot import matplotlib, h5py, numpy"
  echo "$pass passed, $fail failed"
  [ $fail -eq 0 ] && exit 77 || exit 1
fi
echo "$pass passed, $fail failed"
[ $fail -eq 0 ]
