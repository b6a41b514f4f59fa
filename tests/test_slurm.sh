#!/usr/bin/env bash
# A campaign under a real Slurm batch scheduler, stopped by its time limit:
#  1. starts the one-node cluster of scripts/slurm-local.sh (installs Debian's slurm-wlm
#     and munge when missing; exit 77, a skip, when that is impossible);
#  2. submits a campaign of 2 samples x 2 CSRs (minutes of compute on one thread)
#     as a batch job with `--time=1`: at the limit Slurm sends SIGTERM to the job's
#     processes, the running case writes its checkpoint and the manifest marks it
#     interrupted (job state TIMEOUT, not every case done, none left running);
#  3. submits the same job script again until the campaign is complete: the
#     interrupted cases resume from their checkpoints;
#  4. compares with the same campaign run without Slurm, uninterrupted (started
#     beside the jobs): the same manifest (times, hosts and attempts aside) and every
#     output file (series.csv, series.h5, checkpoints, ...) bitwise equal.
# A few minutes on an idle machine (every job lasts 60-90 s: Slurm's limits are whole
# minutes, checked every 30 s), far longer on a busy one, so it is not in the default
# ctest run: `ctest -C slurm -L slurm` in the build folder.
# Environment: QS_SLURM_TEST_COUNT spheres per sample (default 500, about 3 min of
# compute: more than one job on one idle core can do, so the limit always strikes);
# QS_SLURM_TEST_MAX_JOBS (default 40) and QS_SLURM_TEST_SECONDS (default 3300) bound
# the resubmissions and the wait for the reference.
# Usage: test_slurm.sh QUICKSAND_BINARY SOURCE_DIR
set -u
source "$(dirname "$0")/lib.sh"
qs_built=$(realpath "$1")
src=$(realpath "$2")
slurm_local="$src/scripts/slurm-local.sh"
t0=$(date +%s)
count=${QS_SLURM_TEST_COUNT:-500}
max_jobs=${QS_SLURM_TEST_MAX_JOBS:-40}
deadline=$((t0 + ${QS_SLURM_TEST_SECONDS:-3300}))  # before ctest's TIMEOUT (3600 s), so the cleanup runs

started_here=0
bash "$slurm_local" status >/dev/null 2>&1 || started_here=1
if ! out=$(bash "$slurm_local" start 2>&1); then
  echo "$out"
  echo "skip: no local Slurm cluster (scripts/slurm-local.sh start failed)"
  exit 77
fi
echo "$out"
eval "$(bash "$slurm_local" env)"

tmp=$(mktemp -d)
jobs_submitted=()
ref_pid=""
cleanup() {
  local j
  for j in "${jobs_submitted[@]}"; do scancel "$j" 2>/dev/null; done
  [ -n "$ref_pid" ] && kill "$ref_pid" 2>/dev/null && wait "$ref_pid" 2>/dev/null
  rm -rf "$tmp"
  [ $started_here = 1 ] && bash "$slurm_local" stop >/dev/null 2>&1
}
trap cleanup EXIT
trap 'exit 143' TERM INT
cd "$tmp"
# A copy of the binary: a rebuild of the tree during the test cannot change it under the jobs.
cp "$qs_built" ./quicksand || { bad "no binary $qs_built"; finish; exit 1; }
qs="$tmp/quicksand"

# The campaign: 2 samples x 2 CSRs (as tests/test_campaign.sh, with more spheres).
campaign_matrix slurm "$count"
# The job script, as one would write it for a cluster (one case at a time, one thread).
cat > job.sh <<SH
#!/bin/bash
#SBATCH --job-name=qs-slurm-test
#SBATCH --nodes=1
#SBATCH --ntasks=1
#SBATCH --cpus-per-task=1
#SBATCH --time=1
#SBATCH --output=$tmp/job-%j.log
cd "$tmp"
"$qs" campaign camp.toml --out slurm --jobs 1 --threads 1 --no-report
SH

# The reference: the same campaign, uninterrupted and without Slurm, beside the jobs.
nice -n 19 "$qs" campaign camp.toml --out ref --jobs 1 --threads 1 --no-report > ref.log 2>&1 &
ref_pid=$!

job_state() { scontrol show job "$1" 2>/dev/null | sed -n 's/.*JobState=\([A-Z_]*\).*/\1/p'; }
# Submits job.sh and waits for the job to end; sets job_id, job_end_state, job_seconds.
run_job() {
  local try
  for try in 1 2 3; do  # a busy machine may make the controller slow to answer
    job_id=$(sbatch --parsable job.sh 2>&1) && break
    [ $try = 3 ] && { bad "sbatch: $job_id"; return 1; }
    sleep 10
  done
  job_id=${job_id%%;*}
  jobs_submitted+=("$job_id")
  local start s
  start=$(date +%s)
  job_end_state=""
  for _ in $(seq 1 300); do
    s=$(job_state "$job_id")
    case "$s" in
      PENDING | CONFIGURING | RUNNING | COMPLETING | SUSPENDED | "") sleep 1 ;;
      *) job_end_state=$s; break ;;
    esac
  done
  job_seconds=$(($(date +%s) - start))
  [ -n "$job_end_state" ] || { bad "job $job_id still '$s' after 300 s"; return 1; }
  return 0
}
count_status() { grep -c "^status = \"$1\"" slurm/manifest.toml 2>/dev/null || true; }
field() { grep -A16 "^id = \"$1\"" slurm/manifest.toml | sed -n "s/^$2 = \"*\([^\"]*\)\"*/\1/p" | head -1; }
progress() {
  echo "$(count_status done) done, $(count_status interrupted) interrupted, $(count_status pending) pending;" \
    "the cases' CPU so far $(awk '/^cpu_seconds = / { s += $3 } END { printf "%.0f", s }' slurm/manifest.toml) s"
}
interrupted_ids() { grep -B6 '^status = "interrupted"' slurm/manifest.toml | sed -n 's/^id = "\(.*\)"/\1/p'; }

# 1. The first job: stopped by the time limit mid-campaign.
run_job || { finish; exit 1; }
first=$job_id
log="job-$first.log"
echo "job $first: $job_end_state after ${job_seconds} s; $(progress)"
[ "$job_end_state" = TIMEOUT ] && grep -q "DUE TO TIME LIMIT" "$log" && ok "job $first stopped by the 1-minute time limit (TIMEOUT)" ||
  bad "job $first ended $job_end_state (the limit did not strike): $(cat "$log")"
grep -q "campaign: signal 15: stopping; the running cases write their checkpoints" "$log" &&
  grep -q "stopped by signal 15;" "$log" && ok "the campaign got SIGTERM and stopped its cases" ||
  bad "no graceful stop in the job log: $(cat "$log")"
n_int=$(count_status interrupted)
n_done=$(count_status done)
n_run=$(count_status running)
[ "$n_int" -ge 1 ] && [ "$n_run" -eq 0 ] && [ "$n_done" -lt 6 ] &&
  ok "manifest: $n_int case(s) interrupted, $n_done of 6 done, none left running" ||
  bad "manifest after the time limit: $n_int interrupted, $n_done done, $n_run running"
interrupted=$(interrupted_ids)
term_at=$(sed -n 's/.*CANCELLED AT \([0-9T:-]*\) DUE TO TIME LIMIT.*/\1/p' "$log" | head -1)
for id in $interrupted; do
  dir=slurm/$(field "$id" folder)
  grep -q "interrupted: stopped by signal 15" "$dir/log.txt" && [ -s "$dir/checkpoint.h5" ] &&
    "$qs" info "$dir/checkpoint.h5" >/dev/null 2>&1 && ok "$id wrote its checkpoint on SIGTERM (a readable checkpoint.h5)" ||
    bad "$id: no checkpoint on SIGTERM: $(tail -3 "$dir/log.txt")"
  # How long the stop took: SIGTERM (Slurm's line, local time) to the case's end in the manifest (UTC).
  ended=$(field "$id" ended)
  if [ -n "$term_at" ] && [ -n "$ended" ]; then
    lag=$(($(date -d "$ended" +%s) - $(date -d "$term_at" +%s)))
    [ "$lag" -lt 30 ] && ok "$id stopped ${lag} s after SIGTERM (SIGKILL would come at 30 s)" ||
      bad "$id stopped ${lag} s after SIGTERM ($term_at, ended $ended)"
  fi
done

# 2. Resubmit the same job script until the campaign is complete.
resumed=0
for _ in $(seq 2 "$max_jobs"); do
  [ "$(count_status done)" -eq 6 ] && break
  [ "$(date +%s)" -lt "$deadline" ] || { echo "out of time (QS_SLURM_TEST_SECONDS)"; break; }
  run_job || break
  echo "job $job_id: $job_end_state after ${job_seconds} s; $(progress)"
  for id in $interrupted; do grep -q "campaign: $id resumes from its checkpoint" "job-$job_id.log" && resumed=$((resumed + 1)); done
  interrupted=$(interrupted_ids)
  case "$job_end_state" in
    COMPLETED | TIMEOUT) ;;
    *) bad "job $job_id ended $job_end_state: $(tail -5 "job-$job_id.log")"; break ;;
  esac
  [ "$(count_status running)" -eq 0 ] || bad "job $job_id left cases running in the manifest"
done
n_jobs=${#jobs_submitted[@]}
[ "$(count_status done)" -eq 6 ] && ok "campaign complete after $n_jobs jobs" ||
  bad "campaign not complete after $n_jobs jobs, $(($(date +%s) - t0)) s: $(progress)"
# The last job ends by itself, or its limit strikes as the campaign finishes.
if [ "$job_end_state" = COMPLETED ]; then
  grep -q "6 of 6 cases done, 0 failed" "job-$job_id.log" && ok "the last job ends normally (COMPLETED)" ||
    bad "last job $job_id: $(tail -3 "job-$job_id.log")"
elif [ "$job_end_state" = TIMEOUT ] && [ "$(count_status done)" -eq 6 ]; then
  ok "the last job's limit struck as the campaign finished (TIMEOUT, 6 of 6 done)"
else
  bad "last job $job_id: $job_end_state"
fi
[ "$resumed" -ge 1 ] && ok "interrupted cases resumed from their checkpoints ($resumed times)" || bad "no interrupted case resumed"

# 3. Against the uninterrupted campaign.
while kill -0 "$ref_pid" 2>/dev/null && [ "$(date +%s)" -lt "$deadline" ]; do sleep 2; done
if kill -0 "$ref_pid" 2>/dev/null; then
  bad "the reference campaign is still running after $(($(date +%s) - t0)) s"
  finish; exit 1
fi
wait "$ref_pid"; rc=$?
ref_pid=""
[ $rc -eq 0 ] && grep -q "6 of 6 cases done, 0 failed" ref.log && ok "reference campaign (no Slurm, uninterrupted)" ||
  bad "reference campaign (rc=$rc): $(cat ref.log)"
manifest_core() { grep -v -E '^(started|ended|host|updated|file|cpu_seconds|attempts) =' "$1/manifest.toml"; }
if diff <(manifest_core ref) <(manifest_core slurm) >/dev/null; then ok "manifests equal (statuses, checkpoint and result hashes, N_IL)"
else bad "manifests differ"; diff <(manifest_core ref) <(manifest_core slurm) | head -10; fi
series=0
for f in ref/*/csr-*/series.csv; do
  cmp -s "$f" "slurm/${f#ref/}" && series=$((series + 1)) || bad "${f#ref/} differs"
done
[ $series -eq 4 ] && ok "4 series.csv bitwise equal"
# Every result file (logs, manifest, lock and report aside).
same_outputs "stopped by Slurm's time limit and resubmitted: the uninterrupted campaign's outputs" ref slurm
echo "slurm_campaign: $n_jobs jobs, $(($(date +%s) - t0)) s; $(slurmctld -V)"
finish
