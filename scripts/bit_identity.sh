#!/usr/bin/env bash
# Runs a fixed set of short scenes covering every engine mode and writes a digest of everything
# they wrote (each particles.h5 dataset and attribute, timing.json without its clock fields,
# CSV frames, the output of --check, --schema, --help and of refused input), so that two builds
# can be compared byte for byte:
#
#   scripts/bit_identity.sh DIGEST [SEDSIM]     # SEDSIM defaults to engine/build/sedsim
#   diff -r /tmp/bitref DIGEST                  # empty: the two builds wrote the same bytes
#
# A reference from an earlier commit: `git archive BASE engine scripts exercises | tar -x -C
# /tmp/base`, `make -C /tmp/base/engine build/sedsim`, then this script with that binary.
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
digest="$(realpath -m "$1")"
sedsim="$(realpath "${2:-$here/engine/build/sedsim}")"
py="$here/.venv/bin/python"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
rm -rf "$digest"
mkdir -p "$digest"
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMPI_MCA_rmaps_base_oversubscribe=1

# each exercise's preset as a scene file
"$py" - "$here/exercises" "$work" <<'PY'
import json, sys, pathlib
src, dst = pathlib.Path(sys.argv[1]), pathlib.Path(sys.argv[2])
for f in sorted(src.glob("[0-9]*.json")):
    (dst / f"preset-{f.stem[:2]}.json").write_text(json.dumps(json.loads(f.read_text())["preset"]))
PY
cp "$here/exercises/profiles/loglaw-sample.csv" "$work/"
# a dense patch of grains thrown about over the bed: thousands of contacts in a few steps
cat >"$work/dense.json" <<'JSON'
{"particles": {"count": 500}, "domain": {"size": [0.01, 0.01, 0.01]}, "fluid": {"depth": 0.01},
 "initial": {"placement": "random", "region_max": [0.01, 0.01, 0.002], "velocity": [0.05, 0, 0],
             "velocity_spread": 0.2},
 "collisions": {"model": "hard-sphere"}, "time": {"duration": 0.004},
 "output": {"interval": 0.002, "progress": 0}}
JSON

short=(time.duration=0.004 output.interval=0.001 output.progress=0)
many=("$work/dense.json")
# name | ranks | arguments
cases=(
  "ex01|1|$work/preset-01.json ${short[*]}"
  "ex02|1|$work/preset-02.json ${short[*]}"
  "ex03|1|$work/preset-03.json ${short[*]}"
  "ex04|1|$work/preset-04.json ${short[*]}"
  "ex05|1|$work/preset-05.json particles.count=300 ${short[*]}"
  "ex06|1|$work/preset-06.json ${short[*]}"
  "ex07|1|$work/preset-07.json ${short[*]}"
  "ex08|1|$work/preset-08.json ${short[*]}"
  "ex09|1|$work/preset-09.json ${short[*]}"
  "ex10|1|$work/preset-10.json ${short[*]}"
  "ex11|1|$work/preset-11.json initial.spin=[0,0,300] ${short[*]}"
  "ex12|1|$work/preset-12.json ${short[*]}"
  "hard|1|${many[*]} collisions.model=hard-sphere"
  "hard-friction|1|${many[*]} collisions.model=hard-sphere collisions.friction=0.3"
  "hard-allpairs|1|${many[*]} collisions.search=all-pairs"
  "soft|1|${many[*]} collisions.model=soft collisions.stiffness=1000 time.dt=2e-6"
  "soft-friction|1|${many[*]} collisions.model=soft collisions.friction=0.3 collisions.stiffness=1000 time.dt=2e-6"
  "soft-friction-skin|1|${many[*]} collisions.model=soft collisions.friction=0.3 collisions.skin=0.0002 collisions.stiffness=1000 time.dt=2e-6"
  "bed-flat|1|${many[*]} bed.kind=flat"
  "bed-lattice|1|${many[*]} bed.kind=lattice bed.slope=0.05"
  "bed-none-open|1|${many[*]} bed.kind=none domain.top=open"
  "table|1|$work/preset-10.json fluid.profile=table ${short[*]}"
  "table-csv|1|$work/preset-10.json fluid.profile=table fluid.table=loglaw-sample.csv ${short[*]}"
  "profiles|1|${many[*]} fluid.profile=linear fluid.velocity=0.3 forces.added_mass=true forces.magnus=true"
  "uniform-single|1|${many[*]} fluid.profile=uniform fluid.velocity=0.3 forces.precision=single"
  "stokes|1|${many[*]} forces.drag=stokes forces.lift=false"
  "constant-drag|1|${many[*]} forces.drag=constant"
  "euler|1|${many[*]} time.integrator=euler"
  "nsv|1|${many[*]} time.integrator=nsv"
  "nsv-half|1|${many[*]} time.integrator=nsv time.nsv_half_term=true"
  "verlet|1|${many[*]} time.integrator=verlet"
  "rk4|1|${many[*]} time.integrator=rk4"
  "exponential|1|${many[*]} time.integrator=exponential"
  "lattice-placement|1|${many[*]} initial.placement=lattice"
  "replicated-1|1|${many[*]} parallel.mode=replicated"
  "replicated-2|2|${many[*]} parallel.mode=replicated"
  "replicated-2-soft|2|${many[*]} parallel.mode=replicated collisions.model=soft collisions.friction=0.3 collisions.stiffness=1000 time.dt=2e-6"
  "domain-1|1|${many[*]} parallel.mode=domain"
  "domain-2|2|${many[*]} parallel.mode=domain"
  "domain-2-hard-friction|2|${many[*]} parallel.mode=domain collisions.friction=0.3"
  "domain-2-soft-friction|2|${many[*]} parallel.mode=domain collisions.model=soft collisions.friction=0.3 collisions.stiffness=1000 time.dt=2e-6"
  "domain-2-sizes|2|$work/preset-07.json parallel.mode=domain particles.count=200 ${short[*]}"
  "count|1|500 ${short[*]}"
)

for c in "${cases[@]}"; do
  IFS='|' read -r name ranks args <<<"$c"
  out="$work/run-$name"
  # shellcheck disable=SC2086
  if [ "$ranks" = 1 ]; then
    (cd "$work" && "$sedsim" $args -o "$out" >"$work/$name.stdout" 2>"$work/$name.stderr") && rc=0 || rc=$?
  else
    (cd "$work" && mpirun --oversubscribe -np "$ranks" "$sedsim" $args -o "$out" \
      >"$work/$name.stdout" 2>"$work/$name.stderr") && rc=0 || rc=$?
  fi
  mkdir -p "$digest/$name"
  echo "$rc" >"$digest/$name/exit"
  # the finishing line names the wall time, mpirun its job id and which rank failed first:
  # keep everything else
  for stream in stdout stderr; do
    sed -E 's/ in [0-9.e+-]+ s wall/ in _ s wall/; s/\[\[[0-9]+,([0-9]+)\],[0-9]+\]/[[JOB,\1],RANK]/; s#'"$work"'#WORK#g' \
      "$work/$name.$stream" >"$digest/$name/$stream"
  done
  [ -d "$out" ] && "$py" "$here/scripts/bit_identity_dump.py" "$out" "$digest/$name"
done

# what is printed rather than written
checks=(
  "check-04|--check $work/preset-04.json"
  "check-07|--check $work/preset-07.json"
  "check-10|--check $work/preset-10.json"
  "check-table-csv|--check $work/preset-10.json fluid.profile=table fluid.table=loglaw-sample.csv"
  "check-count|--check 1000"
  "schema|--schema"
  "help|--help"
  "version|--version"
  "bad-key|--check $work/preset-04.json collisions.modle=soft"
  "bad-value|--check $work/preset-04.json collisions.restitution=2"
  "bad-choice|--check $work/preset-04.json collisions.model=squishy"
  "bad-table|--check $work/preset-10.json fluid.profile=table fluid.table=missing.csv"
  "bad-cross|--check $work/preset-04.json collisions.model=soft time.dt=0.001"
  "bad-run|$work/preset-04.json collisions.modle=soft"
  "bad-option|--frobnicate"
)
for c in "${checks[@]}"; do
  IFS='|' read -r name args <<<"$c"
  mkdir -p "$digest/$name"
  # shellcheck disable=SC2086
  (cd "$work" && "$sedsim" $args >"$work/$name.stdout" 2>"$work/$name.stderr") && rc=0 || rc=$?
  echo "$rc" >"$digest/$name/exit"
  sed -E 's#'"$work"'#WORK#g' "$work/$name.stdout" >"$digest/$name/stdout"
  sed -E 's#'"$work"'#WORK#g' "$work/$name.stderr" >"$digest/$name/stderr"
done
echo "digest of $(ls "$digest" | wc -l) cases in $digest"
