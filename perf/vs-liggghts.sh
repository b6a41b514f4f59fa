#!/usr/bin/env bash
# Side-by-side speed of quicksand, LIGGGHTS 3.8.0 and LAMMPS on the same dense sample.
#   perf/vs-liggghts.sh [STEPS=5000] [REPS=3]
# Builds Release, makes (once; cached in perf/results/) a dense 15625-particle periodic
# sample at p ~ 100 kPa with the paper's materials and dt = 2e-9 s, exports the same
# state to LIGGGHTS (in.lmp) and LAMMPS (in.lammps, same data file), then times
# quicksand with 1 and 2 threads, LIGGGHTS with 1 and 2 MPI ranks and LAMMPS with 1 and
# 2 MPI ranks on the same steps, in REPS interleaved rounds (each configuration once per
# round, so all sample the same spells of load), and prints medians and ratios. Writes
# perf/results/vs-liggghts.json. quicksand and LIGGGHTS must end at the same mean stress
# (1e-6 relative; the exit status says), so the speed is for the same work. Run it on a
# quiet machine.
# Note: the Debian LIGGGHTS build runs this model combination (hertz + history +
# epsd3) in its generic, non-whitelisted path (it says so in a warning; its authors
# quote up to 20% slower than the specialised path).
# LAMMPS (Debian package lammps, 29 Sep 2021; installed here if lmp is missing) runs
# pair granular: hertz/material + damping tsuji + tangential mindlin + rolling sds, with
# the coefficients mapped onto LIGGGHTS' (qs_bench.cpp, write_lammps): the same Hertz
# spring, normal and tangential dashpots and friction, but its sliding test includes
# the dashpot, and sds rolling is a spring-dashpot-slider with one stiffness and damping
# for all contacts (the medians of EPSD3's per-contact values), not EPSD3. Its end mean
# stress is therefore expected to differ slightly: the deviation from quicksand's is
# recorded, and a deviation above LAMMPS_STRESS_BOUND (default 0.02) only warns. One
# extra untimed LAMMPS run with the nominal restitution (tsuji e = LIGGGHTS' e) shows how
# much the damping choice alone moves it.
set -euo pipefail
cd "$(dirname "$0")/.."
source perf/lib.sh
steps=${1:-5000}
reps=${2:-3}
peers_setup "$steps"  # sets $lammps_version, $state, $work, $load_start
# Interleaved rounds: every configuration runs once per round, so all of them sample
# the same spells of load on this shared host (the medians compare like with like).
for k in $(seq "$reps"); do
  time_quicksand_round "$k" "$reps" "$steps"
  for r in 1 2; do
    echo "round $k of $reps: LIGGGHTS, $r rank(s)..."
    run_mpi "$work" liggghts in.lmp "$r" "log.$r.$k"
  done
  for r in 1 2; do
    echo "round $k of $reps: LAMMPS, $r rank(s)..."
    run_mpi "$work" lmp in.lammps "$r" "lmplog.$r.$k"
  done
done
echo "LAMMPS, 1 rank, nominal restitution (untimed)..."
e_nominal=$(sed -n 's/^# Model mapping.*LIGGGHTS e = \([0-9.eE+-]*\) .*/\1/p' "$work/in.lammps")
run_mpi "$work" lmp in.lammps 1 lmplog.nominal -var e_tsuji "$e_nominal"

LAMMPS_STRESS_BOUND=${LAMMPS_STRESS_BOUND:-0.02} /usr/bin/python3 - "$work" "$steps" "$reps" "$lammps_version" "$e_nominal" "$load_start" <<'PY'
import json, re, statistics, sys, os
sys.path.insert(0, "perf")
from peers_lib import parse_log, cpu_model, load_average
work, steps, reps, lmp_version, e_nominal = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4], float(sys.argv[5])
load = {"start": sys.argv[6], "end": load_average()}
bound = float(os.environ["LAMMPS_STRESS_BOUND"])

def parse(path):
    """steps/s of the run and its last mean stress, from a LIGGGHTS or LAMMPS log."""
    r = parse_log(path)
    return r["steps_per_s"], r["mean_stress_end"]

qs = {}
for t in (1, 2):
    runs = [json.load(open(f"{work}/qs_{t}.{k}.json")) for k in range(1, reps + 1)]
    qs[t] = dict(runs[0], runs=[x["steps_per_s"] for x in runs],
                 steps_per_s=statistics.median(x["steps_per_s"] for x in runs))
    qs[t]["ns_per_contact"] = 1e9 * t / (qs[t]["steps_per_s"] * qs[t]["contacts_per_particle"] * qs[t]["particles"])
lig, lig_p, lig_runs, lmp, lmp_p, lmp_runs = {}, {}, {}, {}, {}, {}
for r in (1, 2):
    runs = [parse(f"{work}/log.{r}.{k}") for k in range(1, reps + 1)]
    lig[r], lig_p[r], lig_runs[r] = statistics.median(x for x, _ in runs), runs[-1][1], [x for x, _ in runs]
    runs = [parse(f"{work}/lmplog.{r}.{k}") for k in range(1, reps + 1)]
    lmp[r], lmp_p[r], lmp_runs[r] = statistics.median(x for x, _ in runs), runs[-1][1], [x for x, _ in runs]
_, lmp_p_nominal = parse(f"{work}/lmplog.nominal")
mapping = [l for l in open(f"{work}/export.txt").read().strip().splitlines() if not l.startswith("wrote")]
alpha = lambda e: 1.2728 - 4.2783*e + 11.087*e**2 - 22.348*e**3 + 27.467*e**4 - 18.022*e**5 + 4.8218*e**6
lmp_coeff = next(l for l in open(f"{work}/in.lammps") if l.startswith("pair_coeff"))
e_tsuji = re.search(r"variable e_tsuji index (\S+)", open(f"{work}/in.lammps").read()).group(1)
lmp_coeff = lmp_coeff.replace("${e_tsuji}", e_tsuji).strip()
less_damping = 1 - alpha(e_nominal) / alpha(float(e_tsuji))
cpu = cpu_model()
p_qs = qs[1]["p_end"]
dev = max(abs(p_qs - lig_p[1]) / abs(lig_p[1]), abs(qs[2]["p_end"] - lig_p[1]) / abs(lig_p[1]))
dev_lmp = (lmp_p[1] - p_qs) / abs(p_qs)
dev_lmp_2r = (lmp_p[2] - p_qs) / abs(p_qs)
dev_lmp_nominal = (lmp_p_nominal - p_qs) / abs(p_qs)
res = {
  "particles": qs[1]["particles"], "steps": steps, "repetitions": reps,
  "quicksand_1t_steps_per_s": qs[1]["steps_per_s"], "quicksand_2t_steps_per_s": qs[2]["steps_per_s"],
  "liggghts_1r_steps_per_s": lig[1], "liggghts_2r_steps_per_s": lig[2],
  "ratio_1t_vs_1r": qs[1]["steps_per_s"] / lig[1], "ratio_2t_vs_2r": qs[2]["steps_per_s"] / lig[2],
  "lammps_1r_steps_per_s": lmp[1], "lammps_2r_steps_per_s": lmp[2],
  "ratio_1t_vs_lammps_1r": qs[1]["steps_per_s"] / lmp[1], "ratio_2t_vs_lammps_2r": qs[2]["steps_per_s"] / lmp[2],
  "contacts_per_particle": qs[1]["contacts_per_particle"], "ns_per_contact_1t": qs[1]["ns_per_contact"],
  "pair_kernel_ns_per_contact_1t": qs[1]["pair_kernel_ns_per_contact"],
  "cpu_model": cpu, "simd_architecture": qs[1]["kernel"],
  "mean_stress_end_quicksand": p_qs, "mean_stress_end_liggghts": lig_p[1],
  "mean_stress_relative_deviation": dev, "same_end_state_within_1e-6": dev < 1e-6,
  "mean_stress_end_lammps": lmp_p[1], "mean_stress_end_lammps_2r": lmp_p[2],
  "lammps_mean_stress_relative_deviation": dev_lmp, "lammps_2r_mean_stress_relative_deviation": dev_lmp_2r,
  "lammps_mean_stress_bound": bound, "lammps_within_bound": abs(dev_lmp) <= bound,
  "mean_stress_end_lammps_nominal_restitution": lmp_p_nominal,
  "lammps_nominal_restitution_relative_deviation": dev_lmp_nominal,
  "quicksand_runs_steps_per_s": {1: qs[1]["runs"], 2: qs[2]["runs"]},
  "liggghts_runs_steps_per_s": lig_runs,
  "ratio_vs_liggghts_per_round": {t: [q / l for q, l in zip(qs[t]["runs"], lig_runs[t])] for t in (1, 2)},
  "lammps_runs_steps_per_s": lmp_runs,
  "timing_order": "interleaved rounds: quicksand 1t, 2t, LIGGGHTS 1r, 2r, LAMMPS 1r, 2r, repeated",
  "load_average_1_5_15_min": load,
  "lammps_version": lmp_version, "lammps_pair_granular_available": True,
  "lammps_pair_coeff": lmp_coeff, "lammps_mapping": mapping,
  "note": "Debian liggghts 3.8.0 runs hertz/history/epsd3 in its generic (non-whitelisted) path; medians of the runs",
  "lammps_note": (
    "LAMMPS (Debian, " + lmp_version + ") runs pair granular hertz/material + damping tsuji + tangential mindlin + "
    "rolling sds, nve/sphere, the same data file, dt, skin and steps. Same as LIGGGHTS: Hertz spring (Y*, k_n = 4/3 Y* a), "
    "k_t = 8 G* a, friction mu and the rolling cap mu_r |F_n| R*; tsuji's e is set so that its dashpot alpha sqrt(m* k_n) "
    "equals LIGGGHTS' sqrt(5)|beta(e)| sqrt(m* k_n) (tsuji with the nominal e = " + f"{e_nominal:g}" + " would damp "
    f"{less_damping:.0%} less; that run's end stress is recorded too), and x_gamma_t = sqrt(4 G*/Y*) gives LIGGGHTS' tangential dashpot. Different from LIGGGHTS: "
    "(1) the Coulomb test and the sliding force include the tangential dashpot (LIGGGHTS tests the spring alone and drops "
    "the dashpot while sliding); (2) the tangential history is rotated into the tangent plane keeping its length and "
    "is cleared as soon as a contact opens (LIGGGHTS projects without rescaling and keeps it until the next rebuild); "
    "(3) sds rolling is a spring-dashpot-slider on a rolling displacement with one k_roll and gamma_roll for all "
    "contacts (the medians of EPSD3's per-contact K_r mu_r^2 k_n and dashpot), capped spring+dashpot, while EPSD3's "
    "stiffness K_r k_n mu_r^2 R*^2 and dashpot 2 eta_r sqrt(I_r k_r) vary per contact and it drops the dashpot when "
    "capped. So its end stress differs slightly: the deviation is reported, not held to 1e-6."),
}
os.makedirs("perf/results", exist_ok=True)
json.dump(res, open("perf/results/vs-liggghts.json", "w"), indent=2)
print(f"{'':24}{'1 core':>14}{'2 cores':>14}")
print(f"{'quicksand steps/s':24}{res['quicksand_1t_steps_per_s']:>14.1f}{res['quicksand_2t_steps_per_s']:>14.1f}")
print(f"{'LIGGGHTS steps/s':24}{lig[1]:>14.1f}{lig[2]:>14.1f}")
print(f"{'LAMMPS steps/s':24}{lmp[1]:>14.1f}{lmp[2]:>14.1f}")
print(f"{'ratio vs LIGGGHTS':24}{res['ratio_1t_vs_1r']:>14.2f}{res['ratio_2t_vs_2r']:>14.2f}")
print(f"{'ratio vs LAMMPS':24}{res['ratio_1t_vs_lammps_1r']:>14.2f}{res['ratio_2t_vs_lammps_2r']:>14.2f}")
for t in (1, 2):
    rr = res["ratio_vs_liggghts_per_round"][t]
    print(f"ratio vs LIGGGHTS round by round, {t} core(s): " + " ".join(f"{x:.2f}" for x in rr) + f" (median {statistics.median(rr):.2f})")
print(f"contacts/particle {res['contacts_per_particle']:.3f}, {res['ns_per_contact_1t']:.1f} ns per contact-step (1 thread), SIMD {res['simd_architecture']}")
print(f"end mean stress: quicksand {p_qs:.10g} Pa, LIGGGHTS {lig_p[1]:.10g} Pa, relative deviation {dev:.2e}")
print(f"end mean stress: LAMMPS {lmp_p[1]:.10g} Pa ({dev_lmp:+.2e} relative to quicksand; 2 ranks {dev_lmp_2r:+.2e}; "
      f"nominal tsuji e {lmp_p_nominal:.10g} Pa, {dev_lmp_nominal:+.2e})")
if abs(dev_lmp) > bound:
    print(f"warning: LAMMPS' end mean stress is {abs(dev_lmp):.1%} from quicksand's, above the {bound:.0%} sanity bound")
print(f"load average (1, 5, 15 min): {load['start']} at the start, {load['end']} at the end (2 cores)")
print("wrote perf/results/vs-liggghts.json")
sys.exit(0 if dev < 1e-6 else 1)
PY
