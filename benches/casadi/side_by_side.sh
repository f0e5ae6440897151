#!/usr/bin/env bash
# Side-by-side timing of the whole T1 plan (N = 44, t_f = 0.44 s):
# CasADi + Ipopt (L-BFGS, as in the paper) against beam_handling's
# `beam-handling plan` (Riccati and Ipopt backends), interleaved, ROUNDS times.
# Optional; not part of cargo test or CI. Needs `pip install casadi`.
#
#   benches/casadi/side_by_side.sh [ROUNDS]      (default 3)
#
# Ours is run twice per backend: with the CLI's default robot description
# (robots/panda_beam.urdf, exact right angles; the command the issue names) and
# with the authors' robots/setup_descr_pend_fixed.urdf that the CasADi script
# uses (the identical problem).
set -euo pipefail

HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
ROOT="$(cd "$HERE/../.." && pwd)"
ROUNDS="${1:-3}"
BIN="$ROOT/target/release/beam-handling"
PY="${PYTHON:-python3}"
LOG="$(mktemp -d)"

echo "== $(date -u '+%Y-%m-%d %H:%M:%S UTC')  $(nproc) cores"
echo "== python: $($PY --version 2>&1), casadi $($PY -c 'import casadi; print(casadi.__version__)')"
echo "== cargo build --release (outside the timing)"
(cd "$ROOT" && cargo build --release 2>&1 | tail -1)
echo "== load before: $(uptime)"

# run NAME CMD...: runs CMD, keeps its output in $LOG/NAME.out and its
# process wall time (s) in $LOG/NAME.wall.
run() {
    local name="$1"; shift
    /usr/bin/time -f %e -o "$LOG/$name.wall" "$@" >"$LOG/$name.out" 2>&1
}

ours_summary() { # file -> "total_ms iterations objective status"
    local f="$1"
    local total it obj status
    total=$(sed -n 's/.*time .* total \([0-9.]*\) ms.*/\1/p' "$f")
    status=$(sed -n 's/^ *status *\([A-Za-z_]*\) in \([0-9]*\) iterations.*/\1/p' "$f")
    it=$(sed -n 's/^ *status *[A-Za-z_]* in \([0-9]*\) iterations.*/\1/p' "$f")
    obj=$(sed -n 's/^ *objective *\([0-9.e+-]*\).*/\1/p' "$f")
    echo "$total $it $obj $status"
}

AUTHORS=(--urdf "$ROOT/robots/setup_descr_pend_fixed.urdf" --frame pendulum_rod)
for r in $(seq 1 "$ROUNDS"); do
    echo "== round $r"
    run "casadi_$r" "$PY" "$HERE/t1_casadi.py" --lbfgs
    run "riccati_$r" "$BIN" plan --task T1 --travel-time 0.44 --solver riccati
    run "ipopt_$r" "$BIN" plan --task T1 --travel-time 0.44 --solver ipopt
    run "riccatiA_$r" "$BIN" plan --task T1 --travel-time 0.44 --solver riccati "${AUTHORS[@]}"
    run "ipoptA_$r" "$BIN" plan --task T1 --travel-time 0.44 --solver ipopt "${AUTHORS[@]}"
    grep '^RESULT' "$LOG/casadi_$r.out" | sed 's/^/  casadi: /'
    echo "  casadi: process wall $(cat "$LOG/casadi_$r.wall") s"
    for k in riccati ipopt riccatiA ipoptA; do
        grep ' time ' "$LOG/${k}_$r.out" | sed "s/^ */  $k: /"
        echo "  $k: $(ours_summary "$LOG/${k}_$r.out" | awk '{print $4" in "$2" it, objective "$3}'), process wall $(cat "$LOG/${k}_$r.wall") s"
    done
done
echo "== load after: $(uptime)"

echo
echo "== summary (CasADi: formulate+build+solve; ours: printed total; A = authors' URDF)"
printf '%-5s | %-28s | %-22s | %-22s | %-22s | %-22s | %s\n' round \
    "CasADi L-BFGS s (it, obj)" "Riccati ms (wall s)" "Ipopt ms (wall s)" \
    "Riccati-A ms (wall s)" "Ipopt-A ms (wall s)" "ratios CasADi/{Ric,Ipo,Ric-A,Ipo-A}"
for r in $(seq 1 "$ROUNDS"); do
    res=$(grep '^RESULT' "$LOG/casadi_$r.out")
    cs=$(sed -n 's/.*total_s=\([0-9.]*\).*/\1/p' <<<"$res")
    cit=$(sed -n 's/.* iter=\([0-9]*\).*/\1/p' <<<"$res")
    cobj=$(sed -n 's/.* objective=\([0-9.]*\).*/\1/p' <<<"$res")
    line=$(printf '%-5s | %-28s' "$r" "$cs (${cit}, ${cobj})")
    ratios=""
    for k in riccati ipopt riccatiA ipoptA; do
        ms=$(ours_summary "$LOG/${k}_$r.out" | awk '{print $1}')
        line="$line | $(printf '%-22s' "$ms ($(cat "$LOG/${k}_$r.wall"))")"
        ratios="$ratios $(awk -v c="$cs" -v m="$ms" 'BEGIN{printf "%.0f", c*1000/m}')"
    done
    echo "$line |$ratios"
done
echo "== raw outputs in $LOG"
