#!/usr/bin/env bash
# Runs the property tests (tests/fuzz_scenarios.rs, tests/fuzz_wire.rs) for about MINUTES
# minutes: rounds of PROPTEST_CASES cases per property (FUZZ_CASES, default 5000; the
# end-to-end `octo` property runs a twentieth of them), each round with a fresh random seed.
# Prints the cases run per property and the failures (with the seed that reproduces each:
# PROPTEST_RNG_SEED=<seed> PROPTEST_CASES=<cases> cargo test --release -p octo-tests
# --test <test>); exits 1 when a property failed, 2 on bad usage.
#
#   nice launch/fuzz.sh 10
set -euo pipefail

usage() {
    echo "usage: launch/fuzz.sh MINUTES   (FUZZ_CASES=N cases per property per round, default 5000)" >&2
    exit 2
}
[[ $# -eq 1 && $1 =~ ^[0-9]+$ && $1 -gt 0 ]] || usage
minutes=$1
cases=${FUZZ_CASES:-5000}
[[ $cases =~ ^[0-9]+$ && $cases -ge 20 ]] || usage

cd "$(dirname "$0")/.."
tests=(--test fuzz_scenarios --test fuzz_wire)
logs=$(mktemp -d "${TMPDIR:-/tmp}/octo-fuzz.XXXXXX")
echo "fuzz: building the property tests (logs in $logs)"
cargo build --release -p octo-tests --tests --bins --quiet

# The properties, as `cargo test -- --list` names them ("name: test").
mapfile -t properties < <(cargo test --release -q -p octo-tests "${tests[@]}" -- --list 2>/dev/null |
    sed -n 's/: test$//p' | sort)
[[ ${#properties[@]} -gt 0 ]] || { echo "fuzz: no property tests found" >&2; exit 1; }
declare -A ran
for p in "${properties[@]}"; do ran[$p]=0; done

start=$SECONDS
deadline=$((start + minutes * 60))
rounds=0
failures=0
failed_rounds=()
while ((SECONDS < deadline)); do
    rounds=$((rounds + 1))
    seed=$(od -An -N8 -tu8 /dev/urandom | tr -d ' ')
    log="$logs/round-$rounds.log"
    if PROPTEST_CASES=$cases PROPTEST_RNG_SEED=$seed \
        cargo test --release -p octo-tests "${tests[@]}" -- --test-threads=2 >"$log" 2>&1; then
        status=ok
    else
        status=FAILED
        failures=$((failures + 1))
        failed_rounds+=("round $rounds seed $seed: $(grep -E '^test .* FAILED$' "$log" | sed 's/^test //; s/ \.\.\. FAILED$//' | tr '\n' ' ')(log $log)")
    fi
    # Cases run: every property that passed ran all its cases (the end-to-end one a twentieth).
    for p in "${properties[@]}"; do
        if grep -qE "^test $p \.\.\. ok$" "$log"; then
            if [[ $p == octo_refuses_* ]]; then
                ran[$p]=$((ran[$p] + cases / 20))
            else
                ran[$p]=$((ran[$p] + cases))
            fi
        fi
    done
    echo "fuzz: round $rounds (seed $seed, $cases cases per property): $status, $(((SECONDS - start) / 60)) min elapsed"
done

echo
echo "fuzz: $rounds rounds in $(((SECONDS - start) / 60)) min $(((SECONDS - start) % 60)) s, $failures failed"
printf '%10s  %s\n' "cases" "property"
total=0
for p in "${properties[@]}"; do
    printf '%10d  %s\n' "${ran[$p]}" "$p"
    total=$((total + ran[$p]))
done
printf '%10d  %s\n' "$total" "in all"
if ((failures > 0)); then
    printf 'fuzz: FAILED: %s\n' "${failed_rounds[@]}"
    exit 1
fi
echo "fuzz: 0 failures"
