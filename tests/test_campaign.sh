#!/usr/bin/env bash
# Campaigns end to end on a tiny matrix (2 samples of 100 spheres x 2 CSRs):
#  1. serial (one machine, 2 cases at once) with the report;
#  2. `mpirun --oversubscribe -n 3`: the same manifest (times and hosts aside) and every
#     output file bitwise the same as the serial campaign's;
#  3. a campaign whose process group is killed (-9) mid-run, then run again: no
#     finished case runs again, the interrupted one resumes from its checkpoint, and
#     every output equals the uninterrupted campaign's;
#  plus refusals of bad campaign files.
# Usage: test_campaign.sh QUICKSAND_BINARY HAVE_MPI(ON|OFF)
set -u
source "$(dirname "$0")/lib.sh"
qs="$1"
have_mpi="${2:-OFF}"
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
cd "$tmp"
# The manifest without what differs by design (times, hosts, the file's path).
manifest_core() { grep -v -E '^(started|ended|host|updated|file|cpu_seconds) =' "$1/manifest.toml"; }

campaign_matrix tiny 100

# 1. Serial, with the report.
expect serial 0 "6 of 6 cases done, 0 failed" -- "$qs" campaign camp.toml --out serial -j 2 -t 1
grep -q 'status = "done"' serial/manifest.toml && [ "$(grep -c 'status = "done"' serial/manifest.toml)" -eq 6 ] &&
  ok "manifest: 6 cases done" || bad "manifest: $(grep status serial/manifest.toml | tr '\n' ' ')"
h=$(grep -A6 'id = "A/prepare"' serial/manifest.toml | sed -n 's/^checkpoint_hash = "\(.*\)"/\1/p')
h2=$(grep -A6 'id = "A/csr-0.3"' serial/manifest.toml | sed -n 's/^checkpoint_hash = "\(.*\)"/\1/p')
[ -n "$h" ] && [ "$h" = "$h2" ] && ok "shear cases record their sample's checkpoint hash" || bad "hashes '$h' '$h2'"
# Fig. 5 is drawn when a test reached initial liquefaction, and only then (no blank figure).
liq=$(awk -F, 'NR > 1 { s += $9 } END { print s + 0 }' serial/report/table2.csv 2>/dev/null)
if [ -s serial/report/table2.md ] && { { [ "${liq:-0}" -gt 0 ] && [ -s serial/report/fig5_csr_vs_nil.png ]; } ||
   { [ "${liq:-0}" -eq 0 ] && [ ! -e serial/report/fig5_csr_vs_nil.png ]; }; }; then
  ok "report written ($liq tests liquefied; Fig. 5 drawn only if some did)"
else bad "report in serial/report: $(ls serial/report 2>&1 | tr '\n' ' ')"; fi
# scripts/shear_results.py: one shear.csv row per test, one crr.csv row per sample, each
# test's CPU time from the manifest.
srcdir=$(cd "$(dirname "$0")/.." && pwd)
if /usr/bin/python3 "$srcdir/scripts/shear_results.py" serial --out results --quicksand "$qs" > sr.log 2>&1; then
  rows=$(($(wc -l < results/shear.csv) - 1)) srows=$(($(wc -l < results/crr.csv) - 1))
  cpu_ok=$(awk -F, 'NR == 1 { for (k = 1; k <= NF; ++k) if ($k == "cpu_seconds") c = k; next }
                    { n += ($c > 0 && $5 == "done") } END { print n + 0 }' results/shear.csv)
  [ "$rows" -eq 4 ] && [ "$srows" -eq 2 ] && [ "$cpu_ok" -eq 4 ] &&
    head -1 results/shear.csv | grep -q "^sample,csr,tau_amp_kPa,p0_kPa,status,n_il," &&
    ok "shear_results.py: 4 tests done with their CPU time, 2 samples" ||
    bad "shear_results.py: $rows tests ($cpu_ok done with CPU), $srows samples: $(cat results/shear.csv)"
else bad "shear_results.py failed: $(cat sr.log)"; fi
# A later run from another root (here: sample B alone, as if A's root were gone) keeps
# A's finished tests from results/ (their series and sample.h5 there), and re-analyses
# them: the same rows; --replace drops them.
mkdir -p partial && ln -s "$PWD/serial/B" partial/B &&
  /usr/bin/python3 -c 'import re,sys; t=open(sys.argv[1]).read(); print("".join(c for c in re.split(r"(?=^\[\[case\]\])", t, flags=re.M) if "sample = \"B\"" in c))' \
    serial/manifest.toml > partial/manifest.toml
cp results/shear.csv shear-before.csv
if /usr/bin/python3 "$srcdir/scripts/shear_results.py" partial --out results --quicksand "$qs" > sr2.log 2>&1 &&
   cmp -s shear-before.csv results/shear.csv && [ "$(($(wc -l < results/crr.csv) - 1))" -eq 2 ]; then
  ok "shear_results.py from a second root keeps the first root's tests, the same rows"
else bad "shear_results.py second root: $(cat sr2.log; diff shear-before.csv results/shear.csv)"; fi
/usr/bin/python3 "$srcdir/scripts/shear_results.py" partial --out results --quicksand "$qs" --replace > sr3.log 2>&1 &&
  [ "$(($(wc -l < results/shear.csv) - 1))" -eq 2 ] && ! grep -q "^s5," results/shear.csv &&
  ok "shear_results.py --replace keeps only the roots' tests" || bad "--replace: $(cat sr3.log results/shear.csv)"
# An unfinished test of a root since gone (here a made-up row of an earlier shear.csv)
# keeps its row as "lost" with its CPU time; a test a root runs again after its earlier
# attempt was lost carries that attempt's time in cpu_seconds_lost, once, run after run.
/usr/bin/python3 - results/shear.csv <<'PY'
import csv, sys
rows = list(csv.DictReader(open(sys.argv[1], newline="")))
keys = list(rows[0])
for r in rows:
    if r["case"] == "B/csr-0.45":
        r.update(status="lost", cpu_seconds="77")
rows.append({k: "" for k in keys} | {"sample": "s5", "csr": "0.9", "status": "running", "cpu_seconds": "100", "case": "A/csr-0.9"})
w = csv.DictWriter(open(sys.argv[1], "w", newline=""), fieldnames=keys)
w.writeheader()
w.writerows(rows)
PY
lost_check='import csv, sys
r = {x["case"]: x for x in csv.DictReader(open(sys.argv[1], newline=""))}
a, b = r.get("A/csr-0.9", {}), r.get("B/csr-0.45", {})
sys.exit(not (a.get("status") == "lost" and a.get("cpu_seconds") == "100" and
              b.get("status") == "done" and float(b.get("cpu_seconds") or 0) > 0 and b.get("cpu_seconds_lost") == "77"))'
/usr/bin/python3 "$srcdir/scripts/shear_results.py" partial --out results --quicksand "$qs" > sr5.log 2>&1 &&
  /usr/bin/python3 -c "$lost_check" results/shear.csv &&
  /usr/bin/python3 "$srcdir/scripts/shear_results.py" partial --out results --quicksand "$qs" > sr6.log 2>&1 &&
  /usr/bin/python3 -c "$lost_check" results/shear.csv &&
  ok "shear_results.py: a lost test keeps its CPU time, and a test run again carries its lost attempt's, once" ||
  bad "lost tests: $(cat sr5.log sr6.log results/shear.csv)"
# A row still "running" whose test a root runs again from the start (the root's account
# is below the row's: that attempt's root is gone) carries the row's time in
# cpu_seconds_lost, once; a kept row (A's, its root gone, back from the rows before
# --replace: its series and sample are still in results/) keeps the time it carries.
/usr/bin/python3 - results/shear.csv shear-before.csv <<'PY'
import csv, sys
rows = list(csv.DictReader(open(sys.argv[1], newline="")))
keys = list(rows[0])
for r in rows:
    if r["case"] == "B/csr-0.3":
        r.update(status="running", cpu_seconds="1000000", cpu_seconds_lost="")
rows += [dict(r, cpu_seconds_lost="55") for r in csv.DictReader(open(sys.argv[2], newline="")) if r["case"] == "A/csr-0.3"]
w = csv.DictWriter(open(sys.argv[1], "w", newline=""), fieldnames=keys)
w.writeheader()
w.writerows(rows)
PY
rerun_check='import csv, sys
r = {x["case"]: x for x in csv.DictReader(open(sys.argv[1], newline=""))}
a, b = r.get("A/csr-0.3", {}), r.get("B/csr-0.3", {})
sys.exit(not (a.get("status") == "done" and a.get("cpu_seconds_lost") == "55" and b.get("status") == "done" and
              0 < float(b.get("cpu_seconds") or 0) < 1e6 and b.get("cpu_seconds_lost") == "1000000"))'
/usr/bin/python3 "$srcdir/scripts/shear_results.py" partial --out results --quicksand "$qs" > sr7.log 2>&1 &&
  /usr/bin/python3 -c "$rerun_check" results/shear.csv &&
  /usr/bin/python3 "$srcdir/scripts/shear_results.py" partial --out results --quicksand "$qs" > sr8.log 2>&1 &&
  /usr/bin/python3 -c "$rerun_check" results/shear.csv &&
  ok "shear_results.py: a test run again from the start carries its earlier attempt's time, once; kept rows keep theirs" ||
  bad "rerun/kept CPU: $(cat sr7.log sr8.log results/shear.csv)"
# A test dropped from the campaign file (its folder kept, no manifest entry) is listed
# as "unknown" with the CPU time of its folder's cpu.toml, which the cost sums count.
mkdir -p dropped && ln -s "$PWD/serial/B" dropped/B &&
  /usr/bin/python3 -c 'import re,sys; t=open(sys.argv[1]).read(); print("".join(c for c in re.split(r"(?=^\[\[case\]\])", t, flags=re.M) if "sample = \"B\"" in c and "id = \"B/csr-0.45\"" not in c))' \
    serial/manifest.toml > dropped/manifest.toml
want=$(/usr/bin/python3 -c 'import tomllib,sys; c=tomllib.load(open(sys.argv[1],"rb"))["cpu_seconds"]; print(f"{c:.0f}"); sys.exit(c <= 0)' \
  serial/B/csr-0.45/cpu.toml) &&
/usr/bin/python3 "$srcdir/scripts/shear_results.py" dropped --out dropped-results --quicksand "$qs" > sr4.log 2>&1 &&
  row=$(grep '^s6,0.45,' dropped-results/shear.csv) &&
  [ "$(echo "$row" | cut -d, -f5)" = unknown ] && [ "$(echo "$row" | cut -d, -f12)" = "$want" ] &&
  ok "shear_results.py: a dropped test keeps its folder's CPU time ($want s)" ||
  bad "dropped test: want unknown, $want s: $(cat sr4.log; grep '^s6,' dropped-results/shear.csv)"
cpu=$(grep -A12 'id = "A/prepare"' serial/manifest.toml | sed -n 's/^cpu_seconds = //p')
awk -v c="$cpu" 'BEGIN { exit !(c > 0) }' && ok "manifest: the preparation's CPU seconds ($cpu)" || bad "cpu_seconds '$cpu'"
expect rerun-noop 0 "6 cases (6 done before)" -- "$qs" campaign camp.toml --out serial --no-report
grep -c '^# quicksand campaign' serial/A/csr-0.3/log.txt | grep -qx 1 && ok "a second run starts nothing" || bad "a finished case ran again"
# A case file whose shear keys changed still owns its prepared sample; a changed
# preparation key does not (the folder is refused, naming the key).
cp -r serial edited && cp s5.toml s5.orig
sed -i 's/^max_cycles = 4$/max_cycles = 5/' s5.toml
expect shear-keys-edited 0 "6 cases (6 done before)" -- "$qs" campaign camp.toml --out edited --no-report
sed -i 's/^mu_1 = 0.2$/mu_1 = 0.3/' s5.toml
expect prep-keys-edited 2 "preparation.mu_1 changed" -- "$qs" campaign camp.toml --out edited --no-report
mv s5.orig s5.toml

# 2. MPI: 3 ranks, dynamic assignment.
if [ "$have_mpi" = ON ] && command -v mpirun >/dev/null; then
  export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMPI_MCA_rmaps_base_oversubscribe=1
  expect mpi 0 "on each of 3 MPI ranks" -- mpirun --oversubscribe -n 3 "$qs" campaign camp.toml --out mpi -t 1 --no-report
  grep -q 'host = ".* rank [12]"' mpi/manifest.toml && ok "cases ran on other ranks" || bad "no case ran on rank 1 or 2"
  if diff <(manifest_core serial) <(manifest_core mpi) >/dev/null; then ok "MPI manifest equals the serial one"
  else bad "manifests differ"; diff <(manifest_core serial) <(manifest_core mpi) | head -10; fi
  same_outputs "MPI outputs equal the serial ones" serial mpi
else
  echo "skip MPI: this build has no MPI (install libopenmpi-dev and openmpi-bin, then rebuild)"
fi

# 3. Kill the whole process group mid-run, then continue.
setsid "$qs" campaign camp.toml --out killed -j 1 -t 1 --no-report > killed.log 2>&1 &
pid=$!
killed=0
for _ in $(seq 1 1200); do
  if grep -q 'id = "A/csr-0.45"' killed/manifest.toml 2>/dev/null &&
     [ "$(grep -A5 'id = "A/csr-0.45"' killed/manifest.toml | grep -c 'status = "done"')" = 1 ] &&
     [ -s killed/B/checkpoint.h5 ]; then
    kill -KILL -- -"$pid" 2>/dev/null && killed=1
    break
  fi
  kill -0 "$pid" 2>/dev/null || break
  sleep 0.1
done
wait "$pid" 2>/dev/null
if [ $killed = 1 ]; then ok "campaign killed during B/prepare"; else bad "the campaign ended before the kill"; fi
grep -q 'status = "running"' killed/manifest.toml && ok "the manifest shows the interrupted case running" ||
  bad "no running case in the manifest after the kill"
cp -a killed killed2  # the same interrupted state, for the order check below
stamp() { stat -c '%i %Y %s' killed/A/prepared.h5 killed/A/csr-0.3/shear_end.h5 killed/A/csr-0.45/series.h5; }
before=$(stamp)
out=$("$qs" campaign camp.toml --out killed -j 1 -t 1 --no-report 2>&1); rc=$?
[ $rc -eq 0 ] && grep -q "6 of 6 cases done" <<<"$out" && ok "the campaign continues to the end" || bad "continue (rc=$rc): $out"
grep -q "B/prepare resumes from its checkpoint" <<<"$out" && ok "the interrupted case resumes from its checkpoint" ||
  bad "B/prepare did not resume: $out"
if grep -q -E "A/(prepare|csr-0.3|csr-0.45) (started|resumes)" <<<"$out"; then bad "a finished case ran again: $out"
else ok "no finished case runs again"; fi
[ "$(stamp)" = "$before" ] && ok "finished cases' files untouched" || bad "finished cases' files changed"
same_outputs "interrupted + continued campaign equals the uninterrupted one" serial killed
# Work an interrupted run left goes on before new work starts: with a CSR added to the
# (prepared) sample A, one slot, the interrupted B/prepare resumes before A/csr-0.6 starts.
sed 's/^csr = \[0.3, 0.45\]/csr = [0.3, 0.45, 0.6]/' camp.toml > camp-more.toml
out=$("$qs" campaign camp-more.toml --out killed2 -j 1 -t 1 --no-report 2>&1); rc=$?
first=$(grep -o -E "campaign: (B/prepare resumes|A/csr-0.6 started)" <<<"$out" | head -1)
[ $rc -eq 0 ] && grep -q "8 of 8 cases done" <<<"$out" && [ "$first" = "campaign: B/prepare resumes" ] &&
  ok "an interrupted case resumes before a newly added one starts" || bad "resume order (rc=$rc, first '$first'): $out"

# A failing sample: reported with its error, its shear cases blocked, not rerun unless asked.
sed 's/^hold_steps = 200$/hold_steps = 200\nmax_steps = 1000/' s5.toml > s5fail.toml
printf '[campaign]\ncsr = [0.3]\n[[sample]]\nname = "F"\ncase = "s5fail.toml"\n[[sample]]\nname = "C"\ncheckpoint = "serial/B/prepared.h5"\n' > fail.toml
expect failing 1 "1 failed, 1 blocked" -- "$qs" campaign fail.toml --out failed -t 1 --no-report
grep -A12 'id = "F/prepare"' failed/manifest.toml | grep -q '^error = ".*max_steps' && ok "the manifest records the error" ||
  bad "no error in the manifest: $(grep -A12 'id = "F/prepare"' failed/manifest.toml | grep error)"
grep -A5 'id = "C/csr-0.3"' failed/manifest.toml | grep -q 'status = "done"' && ok "the other sample's cases still ran" ||
  bad "C/csr-0.3 did not run"
out=$("$qs" campaign fail.toml --out failed -t 1 --no-report 2>&1)
grep -q "failed: F/prepare" <<<"$out" && ! grep -q "F/prepare started" <<<"$out" && ok "failed cases are listed, not rerun" ||
  bad "second run: $out"
out=$("$qs" campaign fail.toml --out failed -t 1 --no-report --retry-failed 2>&1)
grep -q -E "F/prepare (started|resumes)" <<<"$out" && ok "--retry-failed runs them again" || bad "--retry-failed: $out"
[ "$(grep -A12 'id = "F/prepare"' failed/manifest.toml | sed -n 's/^attempts = //p')" = 2 ] && ok "attempts counted" ||
  bad "attempts: $(grep -A12 'id = "F/prepare"' failed/manifest.toml | grep attempts)"

# Refusals naming the culprit.
printf '[campaign]\ncsr = [0.3]\n[[sample]]\ncase = "nope.toml"\n' > bad1.toml
expect missing-case nonzero "nope.toml" -- "$qs" campaign bad1.toml --dry-run
printf '[campaign]\ncsr = [0.3, 3.0]\n[[sample]]\ncase = "s5.toml"\n' > bad2.toml
expect csr-range nonzero "outside (0, 2]" -- "$qs" campaign bad2.toml --dry-run
printf '[campaign]\nspeed = 1\n[[sample]]\ncase = "s5.toml"\ncsr = [0.3]\n' > bad3.toml
expect unknown-key nonzero "unknown key 'campaign.speed'" -- "$qs" campaign bad3.toml --dry-run
printf '[[sample]]\ncase = "s5.toml"\ncsr = [0.3]\n[[sample]]\ncase = "s5.toml"\ncsr = [0.3]\n' > bad4.toml
expect duplicate-sample nonzero "names two samples" -- "$qs" campaign bad4.toml --dry-run
printf '[[sample]]\ncase = "s5.toml"\n' > bad5.toml
expect no-csr nonzero "no 'csr' list" -- "$qs" campaign bad5.toml --dry-run
# csr = [] prepares the samples only (a campaign of preparations).
printf '[campaign]\ncsr = []\n[[sample]]\nname = "P"\ncheckpoint = "serial/A/prepared.h5"\n' > prep-only.toml
expect prep-only 0 "1 of 1 cases done" -- "$qs" campaign prep-only.toml --out preponly -t 1 --no-report
# A sample given as a prepared checkpoint (its case is read from the checkpoint).
printf '[campaign]\ncsr = [0.3]\n[[sample]]\nname = "C"\ncheckpoint = "serial/A/prepared.h5"\n' > ck.toml
expect from-checkpoint 0 "2 cases" -- "$qs" campaign ck.toml --out fromck -t 1 --no-report
cmp -s fromck/C/csr-0.3/series.csv serial/A/csr-0.3/series.csv && ok "a checkpoint sample gives the same shear bits" ||
  bad "checkpoint sample's series differs"
# past_liquefaction: that CSR's test runs its own number of cycles past initial
# liquefaction (0 here, the case says 1): the same bits up to where it stops.
printf '[campaign]\ncsr = [0.3]\n[[sample]]\nname = "C"\ncheckpoint = "serial/A/prepared.h5"\npast_liquefaction = [0.3]\npast_liquefaction_cycles = 0\n' > past.toml
expect past-liquefaction 0 "2 cases" -- "$qs" campaign past.toml --out past -t 1 --no-report
grep -A6 'id = "C/csr-0.3"' past/manifest.toml | grep -q '^cycles_after_liquefaction = 0' &&
  grep -q -- "--cycles-after-liquefaction 0" past/C/csr-0.3/log.txt && ok "past_liquefaction reaches the test's command" ||
  bad "past_liquefaction: $(grep -A6 'id = "C/csr-0.3"' past/manifest.toml)"
n=$(wc -l < past/C/csr-0.3/series.csv)
head -n "$n" serial/A/csr-0.3/series.csv | cmp -s - past/C/csr-0.3/series.csv &&
  ok "past_liquefaction test: the same bits as far as it runs ($n rows)" || bad "past_liquefaction test's series differs"
printf '[campaign]\ncsr = [0.3]\n[[sample]]\ncase = "s5.toml"\npast_liquefaction = [0.45]\n' > bad6.toml
expect past-not-in-csr nonzero "CSR 0.45 is not in the sample's csr list" -- "$qs" campaign bad6.toml --dry-run
# SIGTERM (a batch system's time limit): the running case writes its checkpoint, the
# campaign exits with 143 and the next run resumes it to the same bits.
setsid "$qs" campaign ck.toml --out term -t 1 --no-report > term.log 2>&1 &
pid=$!
for _ in $(seq 1 600); do [ -s term/C/csr-0.3/checkpoint.h5 ] && break; sleep 0.02; done
kill -TERM -- -"$pid" 2>/dev/null
wait "$pid"; rc=$?
if [ $rc -eq 0 ]; then
  echo "note: the case finished before SIGTERM arrived; the graceful stop was not exercised"
else
  [ $rc -eq 143 ] && grep -q "stopping; the running cases write their checkpoints" term.log && ok "SIGTERM stops the campaign (143)" ||
    bad "SIGTERM: rc=$rc $(cat term.log)"
  grep -q "interrupted: stopped by signal 15" term/C/csr-0.3/log.txt && ok "the case wrote its checkpoint on SIGTERM" ||
    bad "case log: $(cat term/C/csr-0.3/log.txt)"
  grep -A5 'id = "C/csr-0.3"' term/manifest.toml | grep -q 'status = "interrupted"' && ok "manifest: interrupted" ||
    bad "manifest: $(grep -A5 'id = "C/csr-0.3"' term/manifest.toml | grep status)"
  expect term-continue 0 "C/csr-0.3 resumes from its checkpoint" -- "$qs" campaign ck.toml --out term -t 1 --no-report
  cmp -s term/C/csr-0.3/series.csv serial/A/csr-0.3/series.csv && ok "stopped by SIGTERM and resumed: same bits" ||
    bad "SIGTERM-resumed series differs"
fi
# SIGKILL (the machine stops under the campaign): the attempt is never reaped, but the
# case's own CPU account, written with its checkpoints, keeps its time in the manifest.
setsid "$qs" campaign ck.toml --out gone -t 1 --no-report > gone.log 2>&1 &
pid=$!
for _ in $(seq 1 600); do [ -s gone/C/csr-0.3/cpu.toml ] && break; sleep 0.02; done
sleep 0.3
kill -KILL -- -"$pid" 2>/dev/null
wait "$pid" 2>/dev/null
cpu_gone=$(sed -n 's/^cpu_seconds = //p' gone/C/csr-0.3/cpu.toml 2>/dev/null)
if [ -s gone/C/csr-0.3/series.h5 ] && [ -s gone/C/csr-0.3/shear_end.h5 ]; then
  echo "note: the case finished before SIGKILL arrived; the CPU account across a kill was not exercised"
elif [ -z "$cpu_gone" ]; then
  bad "no CPU account beside the killed case's checkpoint"
else
  expect gone-continue 0 "C/csr-0.3 resumes from its checkpoint" -- "$qs" campaign ck.toml --out gone -t 1 --no-report
  cpu_man=$(grep -A12 'id = "C/csr-0.3"' gone/manifest.toml | sed -n 's/^cpu_seconds = //p' | head -1)
  awk -v a="$cpu_gone" -v b="${cpu_man:-0}" 'BEGIN { exit !(b >= a && a > 0) }' &&
    ok "killed with the machine and resumed: the manifest keeps the lost attempt's CPU ($cpu_gone -> $cpu_man s)" ||
    bad "manifest cpu_seconds $cpu_man s < the killed attempt's account $cpu_gone s"
fi
printf '[campaign]\ncsr = [0.3]\n[[sample]]\ncheckpoint = "serial/A/PA_stage2.h5"\n' > ck2.toml
expect stage-checkpoint nonzero "is not a prepared sample" -- "$qs" campaign ck2.toml --out x
finish
