#!/usr/bin/env bash
# Instructions per whole 10 s run, counted by valgrind --tool=callgrind:
# repeatable to the instruction, unlike wall time on a shared machine, so
# this is what hot-path changes are judged by. (11 runs minus 1 run, / 10,
# so that process start-up and the first run's page faults cancel out.)
#   scripts/bench_callgrind.sh                      three load cases, 1e-6 and 1e-10
#   scripts/bench_callgrind.sh 1e-6 "opening, constant" "slip ring b1 = -3" ...
#   H=0.001 scripts/bench_callgrind.sh ...          10 s in communication steps of H
# The case names are parts of the names of table A of `cargo bench --bench simulation`;
# "stepper DOPRI5" / "stepper DOP853" run the bare stepper on the damped opening.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
bin=$(cargo bench --locked --bench simulation --no-run --message-format=json 2>/dev/null \
  | python3 -c 'import json, sys
for line in sys.stdin:
    m = json.loads(line)
    if m.get("reason") == "compiler-artifact" and m["target"]["name"] == "simulation" and m.get("executable"):
        print(m["executable"])')
if [ $# -gt 0 ]; then tols=("$1"); shift; cases=("$@"); else
  tols=(1e-6 1e-10); cases=("opening, constant" "slip ring b1 = -3" "braking, smoothed c = 1"); fi
count() { valgrind --tool=callgrind --callgrind-out-file=/dev/null "$bin" --profile "$1" "$2" "$3" ${H:-} 2>&1 \
  | awk '/refs:/ { gsub(",", "", $4); print $4 }'; }
printf "%-30s %6s %12s  %s\n" "load case" "tol" "instr/run" "work"
for tol in "${tols[@]}"; do
  for c in "${cases[@]}"; do
    one=$(count "$c" "$tol" 1); eleven=$(count "$c" "$tol" 11)
    printf "%-30s %6s %12d  %s\n" "$c" "$tol" $(( (eleven - one) / 10 )) "$("$bin" --profile "$c" "$tol" 0 | sed 's/^.*: 0 x //')"
  done
done

# The exported C API (tests/c/bench_dostep.c on the packed FMU's binary), if packed:
# the default case at 1e-6, 10 s in fmi2DoStep calls of 1 ms and of 1 s.
fmu=target/fmu/MovableBridgePowertrain.fmu
if [ -f "$fmu" ] && [ -z "${H:-}" ] && [ $# -eq 0 ]; then
  dir=$(mktemp -d)
  python3 -c 'import sys, zipfile; zipfile.ZipFile(sys.argv[1]).extractall(sys.argv[2])' "$fmu" "$dir"
  guid=$(sed -n 's/.*guid="\([^"]*\)".*/\1/p' "$dir/modelDescription.xml" | head -1)
  cc -O2 -std=c11 -o "$dir/bench_dostep" tests/c/bench_dostep.c -ldl
  ccount() { valgrind --tool=callgrind --callgrind-out-file=/dev/null "$dir/bench_dostep" runs \
    "$dir/binaries/linux64/MovableBridgePowertrain.so" "$guid" "$1" "$2" 2>&1 | awk '/refs:/ { gsub(",", "", $4); print $4 }'; }
  for h in 0.001 1; do
    one=$(ccount $h 1); three=$(ccount $h 3)
    printf "%-30s %6s %12d  10 s in fmi2DoStep calls of h = %s s (C API)\n" "opening, constant" 1e-6 $(( (three - one) / 2 )) $h
  done
  rm -rf "$dir"
fi
