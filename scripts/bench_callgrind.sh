#!/usr/bin/env bash
# Instructions per whole 10 s run, counted by valgrind --tool=callgrind:
# repeatable to the instruction, unlike wall time on a shared machine, so
# this is what hot-path changes are judged by. (11 runs minus 1 run, / 10,
# so that process start-up and the first run's page faults cancel out.)
#   scripts/bench_callgrind.sh                      three load cases, 1e-6 and 1e-10
#   scripts/bench_callgrind.sh 1e-6 "opening, constant" "slip ring b1 = -3" ...
#   H=0.001 scripts/bench_callgrind.sh ...          10 s in communication steps of H
#   scripts/bench_callgrind.sh cases [LIB.so ...]   issue 12's cases through the C API
# The case names are parts of the names of table A of `cargo bench --bench simulation`;
# "stepper DOPRI5" / "stepper DOP853" run the bare stepper on the damped opening.
#
# `cases` counts one 10 s fmi2DoStep of each case of section E of
# scripts/bench.sh (tests/c/bench_dostep.c count) through the packed FMU's
# binary, at 1e-6 and 1e-10, with the ratio of each case with events to the
# plain case (load case 2, constant torques), then issue 12's stiff targets:
# the steep brake (tol 1e-5) against the default braking run, one 1e6 s step
# of the opening against its 10 s run. Further binaries (e.g. one built from
# an older commit, same C API) get a column each, side by side.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
fmu=target/fmu/MovableBridgePowertrain.fmu
# The packed FMU unzipped into $dir, its GUID as an XML parser reads it
# (FMPy's, as in scripts/bench.sh; nothing here parses XML by pattern), and
# the C driver built there.
unpack() {
  dir=$(mktemp -d)
  python3 -c 'import sys, zipfile; zipfile.ZipFile(sys.argv[1]).extractall(sys.argv[2])' "$fmu" "$dir"
  guid=$(.venv/bin/python -c 'import sys; from fmpy import read_model_description; print(read_model_description(sys.argv[1]).guid)' "$dir/modelDescription.xml")
  cc -O2 -std=c11 -o "$dir/bench_dostep" tests/c/bench_dostep.c -ldl -lm
}
refs() { awk '/refs:/ { gsub(",", "", $4); print $4 }'; }

if [ "${1:-}" = cases ]; then
  shift
  bash scripts/build_fmu.sh --locked 2>&1 | tail -1
  unpack
  libs=("$dir/binaries/linux64/MovableBridgePowertrain.so" "$@")
  # Instructions of one run: (3 runs - 1 run) / 2, start-up and first-run page faults cancel.
  ccount() {
    local one three
    one=$(valgrind --tool=callgrind --callgrind-out-file=/dev/null "$dir/bench_dostep" count "$1" "$guid" "$2" "$3" 1 ${4:-} 2>&1 | refs)
    three=$(valgrind --tool=callgrind --callgrind-out-file=/dev/null "$dir/bench_dostep" count "$1" "$guid" "$2" "$3" 3 ${4:-} 2>&1 | refs)
    echo $(( (three - one) / 2 ))
  }
  echo "Instructions per 10 s run, one fmi2DoStep (callgrind), and the ratio to the plain case of the same binary"
  for i in "${!libs[@]}"; do echo "  binary $i: ${libs[$i]}$([ "$i" -eq 0 ] && echo " (this tree, packed)")"; done
  printf "%-11s %6s" case tol
  for i in "${!libs[@]}"; do printf " | %12s %8s" "binary $i" "/plain"; done
  echo
  # Kept for the stiff targets' ratios below: the default braking and opening runs at 1e-6.
  declare -A braking=() opening=()
  for tol in 1e-6 1e-10; do
    declare -A plain=()
    for c in plain slipring smoothed constbrake opening squirrel; do
      printf "%-11s %6s" "$c" "$tol"
      for i in "${!libs[@]}"; do
        n=$(ccount "${libs[$i]}" "$c" "$tol")
        [ "$c" = plain ] && plain[$i]=$n
        [ "$c/$tol" = smoothed/1e-6 ] && braking[$i]=$n
        [ "$c/$tol" = opening/1e-6 ] && opening[$i]=$n
        printf " | %12d %7.3fx" "$n" "$(awk -v a="$n" -v b="${plain[$i]}" 'BEGIN { print a / b }')"
      done
      echo
    done
  done
  # A stiff run before issue 12 takes ~1 s, ~1 min under callgrind: SKIP_STIFF=1 skips these.
  if [ -z "${SKIP_STIFF:-}" ]; then
    echo "Stiff targets: instructions per run, and the ratio to the default braking (smoothed, 1e-6) / the 10 s opening (1e-6) run of the table"
    # The references are the table's runs above (one 10 s step each), not counted again.
    for row in "steep 1e-5 10 braking steep brake" "opening 1e-6 1e6 opening opening, 1e6 s"; do
      read -r c tol t_end ref label <<< "$row"
      printf "%-24s %6s" "$label" "$tol"
      for i in "${!libs[@]}"; do
        n=$(ccount "${libs[$i]}" "$c" "$tol" "$t_end")
        if [ "$ref" = braking ]; then r=${braking[$i]}; else r=${opening[$i]}; fi
        printf " | %12d %7.2fx" "$n" "$(awk -v a="$n" -v b="$r" 'BEGIN { print a / b }')"
      done
      echo
    done
  fi
  rm -rf "$dir"
  exit 0
fi

bin=$(cargo bench --locked --bench simulation --no-run --message-format=json 2>/dev/null \
  | python3 -c 'import json, sys
for line in sys.stdin:
    m = json.loads(line)
    if m.get("reason") == "compiler-artifact" and m["target"]["name"] == "simulation" and m.get("executable"):
        print(m["executable"])')
if [ $# -gt 0 ]; then tols=("$1"); shift; cases=("$@"); else
  tols=(1e-6 1e-10); cases=("opening, constant" "slip ring b1 = -3" "braking, smoothed c = 1"); fi
count() { valgrind --tool=callgrind --callgrind-out-file=/dev/null "$bin" --profile "$1" "$2" "$3" ${H:-} 2>&1 | refs; }
printf "%-30s %6s %12s  %s\n" "load case" "tol" "instr/run" "work"
for tol in "${tols[@]}"; do
  for c in "${cases[@]}"; do
    one=$(count "$c" "$tol" 1); eleven=$(count "$c" "$tol" 11)
    printf "%-30s %6s %12d  %s\n" "$c" "$tol" $(( (eleven - one) / 10 )) "$("$bin" --profile "$c" "$tol" 0 | sed 's/^.*: 0 x //')"
  done
done

# The exported C API (tests/c/bench_dostep.c on the packed FMU's binary), if packed:
# the default case at 1e-6, 10 s in fmi2DoStep calls of 1 ms and of 1 s.
if [ -f "$fmu" ] && [ -z "${H:-}" ] && [ $# -eq 0 ]; then
  unpack
  ccount() { valgrind --tool=callgrind --callgrind-out-file=/dev/null "$dir/bench_dostep" runs \
    "$dir/binaries/linux64/MovableBridgePowertrain.so" "$guid" "$1" "$2" 2>&1 | refs; }
  for h in 0.001 1; do
    one=$(ccount $h 1); three=$(ccount $h 3)
    printf "%-30s %6s %12d  10 s in fmi2DoStep calls of h = %s s (C API)\n" "opening, constant" 1e-6 $(( (three - one) / 2 )) $h
  done
  rm -rf "$dir"
fi
