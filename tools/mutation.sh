#!/usr/bin/env bash
# Mutation testing of the numerical core with mutmut (not part of CI: minutes of CPU per module).
#
#   tools/mutation.sh                     identification/ (least squares, checks, statistics, scaling, dmdc),
#                                         design/baselines.py, slew.py, arguments.py
#   tools/mutation.sh --with-design       ... and design/ccp.py, problem.py, planner.py, solvers.py,
#                                         trace_inverse_ipm.py
#   tools/mutation.sh FILE.py ...         only these files (paths under input_design_ros/)
#   tools/mutation.sh --only GLOB ...     only the mutants whose names match (fnmatch; repeatable),
#                                         e.g. --only 'input_design_ros.identification.dmdc.*'
#   tools/mutation.sh --sample N [--seed S] FILE.py ...
#                                         a uniform random sample of N of the generated mutants
#                                         (of those matching --only, if given), drawn with seed S
#                                         (default 12); prints the killed fraction with a 95 %
#                                         Wilson interval, per module and overall
#
# Sampling: mutmut generates every mutant and records which tests reach which function; the
# sample is then a fixed-seed random.Random(S).sample of the sorted mutant names, run in
# chunks of MUTATION_CHUNK (default 40) in the sample's order. Each chunk is a uniform sample
# in itself, so when MUTATION_TIMEOUT runs out between or inside a chunk, the run stops and
# scores only the chunks that finished (a chunk cut short is dropped whole: mutmut runs the
# fast mutants first, so a partial chunk would bias the estimate). The same N and S give the
# same names (for the same tree and mutmut version).
#
# Environment: MUTATION_DIR (scratch copy of the tree, default /tmp/input-design-mutation),
# MUTATION_JOBS (parallel workers, default 1: the machine is shared), MUTATION_TIMEOUT (s, whole
# run, default 3600). Needs ./run test to have made .venv; installs tools/requirements-mutation.txt
# into it. Prints the score and writes the survivors to $MUTATION_DIR/survivors.txt; the
# current score and why each survivor lives are in docs/mutation.md.
#
# mutmut runs in a copy of the tree (its mutants/ folder and the [mutmut] section it needs in
# setup.cfg stay out of the worktree). Per mutant it runs only the selected tests that reach the
# mutated function (it records which tests call what on a first clean run).
# The whole script is one { ... } group, so bash reads all of it before running any: editing
# this file while a run goes (an hour) cannot change or break the running copy.
{
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="${VENV:-$ROOT/.venv}"
WORK="${MUTATION_DIR:-/tmp/input-design-mutation}"
JOBS="${MUTATION_JOBS:-1}"
LIMIT="${MUTATION_TIMEOUT:-3600}"

CORE=(identification/checks.py identification/least_squares.py identification/statistics.py
      identification/scaling.py identification/dmdc.py design/baselines.py design/slew.py design/arguments.py)
# The rest of design/: joins with --with-design (or name the files); ~4,200 mutants, so see --sample.
DESIGN=(design/ccp.py design/problem.py design/planner.py design/solvers.py design/trace_inverse_ipm.py)
# The fast tests that guard the core: no ROS graph, no JSBSim, no CLI subprocesses.
TESTS=(test/identification/test_checks.py test/identification/test_least_squares.py
       test/identification/test_statistics.py test/identification/test_scaling.py test/identification/test_dmdc.py
       test/identification/test_dmdc_randomized.py test/design/test_baselines.py test/design/test_slew.py
       test/design/test_arguments.py test/loop/test_session.py)
# test/design/test_planner_fuzz.py is left out: 16 s a run, and it checks deadlines (tracing slows it).
DESIGN_TESTS=(test/design/test_problem.py test/design/test_solvers.py test/design/test_trace_inverse_ipm.py
              test/design/test_ccp.py test/design/test_planner.py test/design/test_bounds.py test/design/test_validity.py)

files=()
only=()
sample=0
seed=12
with_design=0
while [[ $# -gt 0 ]]; do
  case "$1" in
    --with-design) files+=("${CORE[@]}" "${DESIGN[@]}"); with_design=1 ;;
    --only) only+=("$2"); shift ;;
    --sample) sample="$2"; shift ;;
    --seed) seed="$2"; shift ;;
    -h|--help) sed -n 2,35p "$0"; exit 0 ;;
    *) files+=("$1") ;;
  esac
  shift
done
if [[ ${#files[@]} -eq 0 ]]; then files=("${CORE[@]}"); fi
# The design tests join whenever a design/ module other than baselines.py is mutated.
for f in "${files[@]}"; do
  if [[ " ${DESIGN[*]} " == *" $f "* ]]; then with_design=1; fi
done
if [[ $with_design -eq 1 ]]; then TESTS+=("${DESIGN_TESTS[@]}"); fi
[[ "$sample" =~ ^[0-9]+$ && "$seed" =~ ^-?[0-9]+$ ]] || { echo "--sample and --seed take integers" >&2; exit 2; }
sel=()
for t in "${TESTS[@]}"; do
  if [[ -e "$ROOT/$t" ]]; then sel+=("$t"); else echo "note: $t not in this tree, not used" >&2; fi
done
[[ -x "$VENV/bin/python" ]] || { echo "no $VENV: run ./run test first" >&2; exit 1; }
"$VENV/bin/python" -m pip --disable-pip-version-check install -q -r "$ROOT/tools/requirements-mutation.txt" \
  2> >(grep -v "^WARNING: Location 'file:///" >&2)

rm -rf "$WORK"
mkdir -p "$WORK"
cp -r "$ROOT/input_design_ros" "$ROOT/test" "$ROOT/pytest.ini" "$ROOT/setup.cfg" "$WORK/"
find "$WORK" -name __pycache__ -prune -exec rm -rf {} +
{
  echo
  echo "[mutmut]"
  echo "source_paths = input_design_ros"
  echo "also_copy = pytest.ini"
  echo "only_mutate ="
  for f in "${files[@]}"; do echo "    input_design_ros/$f"; done
  echo "pytest_add_cli_args_test_selection ="
  for t in "${sel[@]}"; do echo "    $t"; done
  # -p no:cacheprovider: no .pytest_cache writes from forked workers; -x: a mutant is killed
  # by the first failing test, so stop there.
  echo "pytest_add_cli_args ="
  echo "    -x"
  echo "    -p"
  echo "    no:cacheprovider"
} >>"$WORK/setup.cfg"

cd "$WORK"
export AMENT_PREFIX_PATH="$VENV" RMW_IMPLEMENTATION=rmw_fastrtps_cpp OMP_NUM_THREADS=1 \
  OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1
status=0
if [[ $sample -eq 0 ]]; then
  nice -n 19 timeout "$LIMIT" "$VENV/bin/mutmut" run --max-children "$JOBS" "${only[@]}" >"$WORK/run.log" 2>&1 || status=$?
  "$VENV/bin/mutmut" results --all true >"$WORK/results.txt" 2>&1 || true
  : >"$WORK/sample.txt"
else
  start=$SECONDS
  # Generate the mutants and record which tests reach what: a run filtered to a name that
  # matches nothing stops (mutmut's "nothing matches") right after the stats are saved.
  nice -n 19 timeout "$LIMIT" "$VENV/bin/mutmut" run --max-children "$JOBS" "no-such-mutant" >"$WORK/generate.log" 2>&1 || true
  [[ -s mutants/mutmut-stats.json ]] || { cat "$WORK/generate.log" >&2; echo "mutmut did not generate mutants" >&2; exit 1; }
  "$VENV/bin/mutmut" results --all true >"$WORK/results-all.txt" 2>&1 || true
  "$VENV/bin/python" - "$WORK/results-all.txt" "$sample" "$seed" "${only[@]}" >"$WORK/sample.txt" <<'PY'
import fnmatch, json, random, sys
path, n, seed, globs = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4:]
names = sorted({line.strip().rpartition(": ")[0] for line in open(path) if "__mutmut_" in line})
if globs:
    names = [x for x in names if any(x == g or fnmatch.fnmatch(x, g) for g in globs)]
pick = random.Random(seed).sample(names, min(n, len(names)))
print(f"# population {len(names)} seed {seed}", file=sys.stderr)
# What the sample is drawn from, per module (with --only: the matching mutants, not the file's).
per = {}
for x in names:
    key = x.split(".x")[0].split("ǁ")[0]
    per[key] = per.get(key, 0) + 1
with open("population.json", "w") as f:
    json.dump(per, f)
print("\n".join(pick))
PY
  mapfile -t picked <"$WORK/sample.txt"
  chunk="${MUTATION_CHUNK:-40}"
  : >"$WORK/sample-done.txt"
  : >"$WORK/run.log"
  for ((i = 0; i < ${#picked[@]}; i += chunk)); do
    left=$((LIMIT - (SECONDS - start)))
    if [[ $left -le 0 ]]; then status=124; break; fi
    part=("${picked[@]:i:chunk}")
    cs=$SECONDS
    if nice -n 19 timeout "$left" "$VENV/bin/mutmut" run --max-children "$JOBS" "${part[@]}" >>"$WORK/run.log" 2>&1; then
      printf '%s\n' "${part[@]}" >>"$WORK/sample-done.txt"
      echo "chunk $((i / chunk + 1)): ${#part[@]} mutants in $((SECONDS - cs)) s" >&2
    else
      status=$?
      echo "chunk $((i / chunk + 1)) did not finish (exit $status); scoring the $(wc -l <"$WORK/sample-done.txt") mutants of the chunks before it" >&2
      break
    fi
  done
  "$VENV/bin/mutmut" results --all true >"$WORK/results-all.txt" 2>&1 || true
  # Only the finished chunks count; the rest of the population stays "not checked".
  "$VENV/bin/python" - "$WORK/results-all.txt" "$WORK/sample-done.txt" >"$WORK/results.txt" <<'PY'
import sys
done = set(open(sys.argv[2]).read().split())
for line in open(sys.argv[1]):
    name, sep, verdict = line.strip().rpartition(": ")
    if sep and "__mutmut_" in name:
        print(f"{name}: {verdict if name in done else 'not checked'}")
PY
fi
grep -E ': (survived|no tests|timeout|suspicious|segfault)' "$WORK/results.txt" | grep -v ': timeout' >"$WORK/survivors.txt" || true
"$VENV/bin/python" - "$WORK/results.txt" "$WORK/sample.txt" <<'PY'
import collections, json, math, sys
counts = collections.Counter()
per_file = collections.defaultdict(collections.Counter)
for line in open(sys.argv[1]):
    name, sep, verdict = line.strip().rpartition(": ")
    if not sep or "__mutmut_" not in name:
        continue
    counts[verdict] += 1
    per_file[name.split(".x")[0].split("ǁ")[0]][verdict] += 1
sampled = any(line.strip() for line in open(sys.argv[2]))


def wilson(k, n, z=1.959964):
    """95 % Wilson score interval for a binomial proportion k/n."""
    if n == 0:
        return None
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return [round(centre - half, 4), round(centre + half, 4)]


def summary(c):
    # Not checked: outside --only or the sample, or the run hit its time limit.  A timeout
    # counts as killed (the mutant made the tests hang, which a real run would notice); "no
    # tests" (no selected test reaches the function) counts as surviving.
    total = sum(n for v, n in c.items() if v != "not checked")
    killed = c["killed"] + c["timeout"]
    out = {"checked": total, "killed": killed, "timeout": c["timeout"], "survived": c["survived"],
           "no_tests": c["no tests"], "score": round(killed / total, 4) if total else None}
    if sampled:
        out["wilson95"] = wilson(killed, total)
    else:
        out["not_checked"] = c["not checked"]
    return out


report = summary(counts)
report["per_module"] = {k: summary(v) if sampled else dict(v) for k, v in sorted(per_file.items())}
if sampled:
    report["population"] = json.load(open("population.json"))  # what the sample was drawn from
print(json.dumps(report, indent=1))
PY
echo "survivors: $WORK/survivors.txt (show one: cd $WORK && $VENV/bin/mutmut show NAME)"
exit "$status"
}
