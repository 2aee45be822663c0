#!/usr/bin/env bash
# Mutation testing of the numerical core with mutmut (not part of CI: minutes of CPU per module).
#
#   tools/mutation.sh                     identification.py, dmdc.py, design/baselines.py
#   tools/mutation.sh --with-design       ... and design/ccp.py, problem.py, planner.py, solvers.py
#   tools/mutation.sh FILE.py ...         only these files (paths under input_design_ros/)
#   tools/mutation.sh --only GLOB ...     only the mutants whose names match (fnmatch; repeatable),
#                                         e.g. --only 'input_design_ros.dmdc.*'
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
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="${VENV:-$ROOT/.venv}"
WORK="${MUTATION_DIR:-/tmp/input-design-mutation}"
JOBS="${MUTATION_JOBS:-1}"
LIMIT="${MUTATION_TIMEOUT:-3600}"

CORE=(identification.py dmdc.py design/baselines.py)
# design/ is being rewritten; these join the run with --with-design once their tests settle.
DESIGN=(design/ccp.py design/problem.py design/planner.py design/solvers.py)
# The fast tests that guard the core: no ROS graph, no JSBSim, no CLI subprocesses.
TESTS=(test/test_identification.py test/test_identification_contract.py test/test_dmdc.py test/test_baselines.py test/test_baselines_contract.py test/test_session.py
       test/test_properties.py)
DESIGN_TESTS=(test/test_design.py)

files=()
only=()
while [[ $# -gt 0 ]]; do
  case "$1" in
    --with-design) files+=("${CORE[@]}" "${DESIGN[@]}"); TESTS+=("${DESIGN_TESTS[@]}") ;;
    --only) only+=("$2"); shift ;;
    -h|--help) sed -n 2,19p "$0"; exit 0 ;;
    *) files+=("$1") ;;
  esac
  shift
done
if [[ ${#files[@]} -eq 0 ]]; then files=("${CORE[@]}"); fi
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
nice -n 19 timeout "$LIMIT" "$VENV/bin/mutmut" run --max-children "$JOBS" "${only[@]}" >"$WORK/run.log" 2>&1 || status=$?
"$VENV/bin/mutmut" results --all true >"$WORK/results.txt" 2>&1 || true
grep -E ': (survived|no tests|timeout|suspicious)' "$WORK/results.txt" >"$WORK/survivors.txt" || true
"$VENV/bin/python" - "$WORK/results.txt" <<'PY'
import collections, json, sys
counts = collections.Counter()
per_file = collections.defaultdict(collections.Counter)
for line in open(sys.argv[1]):
    name, sep, verdict = line.strip().rpartition(": ")
    if not sep or "__mutmut_" not in name:
        continue
    counts[verdict] += 1
    per_file[name.split(".x")[0].split("ǁ")[0]][verdict] += 1
# Not checked: outside --only, or the run hit its time limit.  A timeout counts as killed
# (the mutant made the tests hang, which a real run would notice).
total = sum(n for v, n in counts.items() if v != "not checked")
killed = counts["killed"] + counts["timeout"]
print(json.dumps({"checked": total, "not_checked": counts["not checked"], "killed": counts["killed"],
                  "timeout": counts["timeout"], "survived": counts["survived"], "no_tests": counts["no tests"],
                  "score": round(killed / total, 4) if total else None,
                  "per_module": {k: dict(v) for k, v in sorted(per_file.items())}}, indent=1))
PY
echo "survivors: $WORK/survivors.txt (show one: cd $WORK && $VENV/bin/mutmut show NAME)"
exit "$status"
