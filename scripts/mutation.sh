#!/usr/bin/env bash
# Mutation testing of the cores with cosmic-ray (docs/mutation.md: how to read the results, the
# latest figures and every surviving mutant explained). Not part of CI's time budget.
#
#   bash scripts/mutation.sh [--sample N] [--seed S] [--until HH:MM] [--timeout S] [--list]
#                            [--report] [TARGET ...]
#
# TARGET names come from the table below (default: $DEFAULT_TARGETS); "all" runs every one.
# Each target mutates one module (optionally only some of its functions) and runs its test
# subset against every mutant, in a scratch copy of the committed tree (HEAD; the work tree is
# never touched, so other work can go on), under `nice -n 15`, one mutant at a time.
#   --sample N   a seeded random sample of N mutants per target (default: all of them)
#   --until T    stop at T (UTC, HH:MM) whatever the progress; a later run resumes
#   --timeout S  per-mutant test timeout (default: 4 x the unmutated run, at least 60 s)
#   --report     only print the results of the sessions so far
#   --fresh      forget earlier sessions of the named targets
# Results: $MUTATION_DIR (default /tmp/ins-mutation) holds one cosmic-ray session per target
# (NAME.sqlite, resumed by the next run) and survivors-NAME.txt with the diff of every
# surviving mutant. The tool is pinned in scripts/mutation-requirements.lock and installed into
# .venv/mutation on first use (the project's set-up does not install it).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
out_dir="${MUTATION_DIR:-/tmp/ins-mutation}"

# name | module | functions ('*' = whole module) | tests (pytest paths, run with -x)
TARGETS="
nav_step_loop|src/ins_nav_core/ins_nav_core/step.py|navigate_block|tests/nav/test_block_events.py
nav_righting|src/ins_nav_core/ins_nav_core/righting.py|correction|tests/nav/test_gains.py tests/nav/test_righting_init.py
gps_nmea_fields|src/ins_gps_bridge/ins_gps_bridge/nmea_fields.py|*|tests/gps/test_nmea_interpreter.py tests/gps/test_nmea_framing.py tests/gps/test_hemispheres.py tests/gps/test_nmea_field_gaps.py
gps_nmea|src/ins_gps_bridge/ins_gps_bridge/nmea.py|*|tests/gps/test_nmea_interpreter.py tests/gps/test_nmea_framing.py tests/gps/test_hemispheres.py tests/gps/test_nmea_field_gaps.py tests/gps/test_receivers_at_serial_speed.py
bag_writer|src/ins_bag/ins_bag/writer.py|*|tests/bag/test_bag_io.py tests/bag/test_write_many.py tests/bag/test_writer_flush.py
bag_reader|src/ins_bag/ins_bag/reader.py|*|tests/bag/test_bag_io.py tests/bag/test_write_many.py tests/bag/test_foreign_bags.py tests/bag/test_columns.py
bag_columns|src/ins_bag/ins_bag/columns.py|*|tests/bag/test_columns.py
bag_recover|src/ins_bag/ins_bag/recover.py|*|tests/bag/test_bag_io.py tests/bag/test_foreign_bags.py
daq_board|src/ins_daq_driver/ins_daq_driver/board.py|*|tests/daq/test_board.py tests/daq/test_board_file_gaps.py
daq_sim_source|src/ins_daq_driver/ins_daq_driver/sim_source.py|*|tests/daq/test_sim.py tests/daq/test_source_contract.py
daq_nidaqmx_source|src/ins_daq_driver/ins_daq_driver/nidaqmx_source.py|*|tests/daq/test_source_contract.py
"
DEFAULT_TARGETS="nav_step_loop gps_nmea_fields bag_writer daq_board"

sample=0 seed=18 until="" timeout="" report_only=0 fresh=0 targets=()
while [ $# -gt 0 ]; do
    case "$1" in
        --sample) sample="$2"; shift 2 ;;
        --seed) seed="$2"; shift 2 ;;
        --until) until="$2"; shift 2 ;;
        --timeout) timeout="$2"; shift 2 ;;
        --report) report_only=1; shift ;;
        --fresh) fresh=1; shift ;;
        --list) printf '%s\n' "$TARGETS" | sed '/^$/d' | cut -d'|' -f1,2,3; exit 0 ;;
        -h|--help) sed -n '2,20p' "$0"; exit 0 ;;
        all) read -ra targets <<< "$(printf '%s\n' "$TARGETS" | sed '/^$/d' | cut -d'|' -f1 | tr '\n' ' ')"; shift ;;
        -*) echo "mutation.sh: unknown option $1 (--help)" >&2; exit 2 ;;
        *) targets+=("$1"); shift ;;
    esac
done
[ ${#targets[@]} -gt 0 ] || read -ra targets <<< "$DEFAULT_TARGETS"

deadline=0
if [ -n "$until" ]; then
    deadline=$(date -u -d "$until" +%s) || { echo "mutation.sh: --until wants HH:MM (UTC)" >&2; exit 2; }
    [ "$deadline" -gt "$(date -u +%s)" ] || deadline=$((deadline + 86400))
fi

# The tool: pinned in scripts/mutation-requirements.lock, in its own venv (not the project's
# set-up, which stays as fast as before).
tool_venv="$root/.venv/mutation"
lock="$root/scripts/mutation-requirements.lock"
lock_hash="$(sha256sum "$lock" | cut -c1-16)"
if [ "$(cat "$tool_venv/.stamp" 2>/dev/null)" != "$lock_hash" ]; then
    echo "[mutation] installing cosmic-ray ($lock) into $tool_venv" >&2
    python3 -m venv "$tool_venv"
    "$tool_venv/bin/pip" install --quiet --disable-pip-version-check -r "$lock" 2>&1 \
        | grep -v "is ignored: it is neither a file nor a directory" >&2 || true
    "$tool_venv/bin/cosmic-ray" --version >/dev/null || { echo "[mutation] cosmic-ray did not install" >&2; exit 1; }
    echo "$lock_hash" > "$tool_venv/.stamp"
fi
crpy="$tool_venv/bin/python"

# the venv and the built workspace (ROS messages); MUTATION_NO_SETUP=1 skips it
[ "$report_only" = 1 ] || [ -n "${MUTATION_NO_SETUP:-}" ] || bash scripts/setup.sh
# shellcheck disable=SC1091
source scripts/env.sh >/dev/null
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( (RANDOM % 100) + 101 ))}"
mkdir -p "$out_dir"
tree="$out_dir/tree"
export NUMBA_CACHE_DIR="$out_dir/numba-cache"

copy_tree() {  # the committed tree (HEAD), mutated there only: uncommitted edits stay out
    rm -rf "$tree"
    mkdir -p "$tree"
    git archive --format=tar HEAD | tar -x -C "$tree"
}

stop_leftovers() {  # a test run cut off by --until: end what still runs in the copy, by PID
    local d pid
    for d in /proc/[0-9]*; do
        pid="${d#/proc/}"
        [ "$pid" != "$$" ] && [ "$(readlink "$d/cwd" 2>/dev/null)" = "$tree" ] \
            && kill -TERM "$pid" 2>/dev/null || true
    done
}

# Helper run with the tool's python: sample/filter the session, print the summary.
helper() {
    "$crpy" - "$@" <<'PY'
import random, re, sys
from cosmic_ray.work_db import WorkDB, use_db
from cosmic_ray.work_item import TestOutcome, WorkerOutcome, WorkResult

cmd, db = sys.argv[1], sys.argv[2]
ANNOT = re.compile(r"(->|:)\s*[\w\[\]., |]*$")


def in_annotation(m) -> bool:
    """A `|` of a type annotation under `from __future__ import annotations`: never
    evaluated, so every mutant of it is equivalent."""
    if not m.operator_name.startswith("core/ReplaceBinaryOperator_BitOr_"):
        return False
    try:
        text = open(m.module_path).read()
    except OSError:
        return False
    if "from __future__ import annotations" not in text:
        return False
    line = text.splitlines()[m.start_pos[0] - 1]
    return bool(ANNOT.search(line[:m.start_pos[1]]))


with use_db(db, WorkDB.Mode.open) as wdb:
    if cmd == "select":
        funcs, sample, seed = sys.argv[3], int(sys.argv[4]), int(sys.argv[5])
        items = list(wdb.pending_work_items)
        keep = [it for it in items if (funcs == "*" or any(
            (m.definition_name or "").split(".")[-1] in funcs.split(",") for m in it.mutations))
            and not in_annotation(it.mutations[0])]
        if sample and len(keep) > sample:
            keep = random.Random(seed).sample(keep, sample)
        ids = {it.job_id for it in keep}
        skip = [it.job_id for it in items if it.job_id not in ids]
        if skip:
            wdb.set_multiple_results(skip, WorkResult(output="not selected (function filter or sample)",
                                                      worker_outcome=WorkerOutcome.SKIPPED))
        print(f"{len(keep)} of {len(items)} mutants selected")
    else:  # report
        name, survivors_path = sys.argv[3], sys.argv[4]
        n = {"killed": 0, "survived": 0, "incompetent": 0, "timeout": 0, "error": 0,
             "annotation": 0}
        surv = []
        for item, res in wdb.completed_work_items:
            if res.worker_outcome == WorkerOutcome.SKIPPED:
                continue
            if res.worker_outcome == WorkerOutcome.NORMAL:
                key = {TestOutcome.KILLED: "killed", TestOutcome.SURVIVED: "survived",
                       TestOutcome.INCOMPETENT: "incompetent"}[res.test_outcome]
            elif res.worker_outcome == WorkerOutcome.ABNORMAL:
                key = "timeout"
            else:
                key = "error"
            if key == "survived" and in_annotation(item.mutations[0]):
                key = "annotation"  # equivalent: sessions selected before this filter
            n[key] += 1
            if key == "survived":
                m = item.mutations[0]
                surv.append(f"{m.module_path}:{m.start_pos[0]} {m.operator_name} "
                            f"({m.definition_name})\n{res.diff}\n")
        pending = wdb.num_work_items - wdb.num_results
        dead = n["killed"] + n["timeout"]
        done = dead + n["survived"]
        score = f"{100.0 * dead / done:.1f} %" if done else "-"
        with open(survivors_path, "w") as f:
            f.write("\n".join(surv))
        print(f"{name}: score {score} ({dead} killed incl. {n['timeout']} timeouts, "
              f"{n['survived']} survived, {n['annotation']} equivalent (annotations), "
              f"{n['incompetent']} incompetent, {n['error']} errors, "
              f"{pending} pending){' PARTIAL' if pending else ''}")
PY
}

status=0
for name in "${targets[@]}"; do
    line="$(printf '%s\n' "$TARGETS" | grep "^$name|" || true)"
    [ -n "$line" ] || { echo "mutation.sh: unknown target $name (--list)" >&2; exit 2; }
    IFS='|' read -r _ module funcs tests <<< "$line"
    db="$out_dir/$name.sqlite"
    cfg="$out_dir/$name.toml"
    if [ "$report_only" = 1 ]; then
        [ -f "$db" ] && helper report "$db" "$name" "$out_dir/survivors-$name.txt"
        continue
    fi
    if [ "$deadline" -gt 0 ] && [ "$(date -u +%s)" -ge "$deadline" ]; then
        echo "[mutation] $name: not started (--until $until reached)"; continue
    fi
    copy_tree
    # shellcheck disable=SC2086
    test_cmd="python -m pytest -x -q -p no:cacheprovider -m 'not integration' $tests"
    if [ -z "$timeout" ]; then  # the unmutated run: must pass, and sets the timeout
        t0=$(date +%s)
        cap=""
        [ "$deadline" -gt 0 ] && cap="timeout $(( deadline - t0 ))"
        (cd "$tree" && eval "$cap nice -n 15 $test_cmd" >"$out_dir/$name.baseline.log" 2>&1) \
            || { echo "[mutation] $name: the unmutated tests failed or ran past --until ($out_dir/$name.baseline.log)"
                 stop_leftovers; status=1; continue; }
        t_run=$(( $(date +%s) - t0 ))
        t_out=$(( 4 * t_run > 60 ? 4 * t_run : 60 ))
    else
        t_out="$timeout"
    fi
    cat > "$cfg" <<EOF
[cosmic-ray]
module-path = "$module"
timeout = $t_out
excluded-modules = []
test-command = "$test_cmd"

[cosmic-ray.distributor]
name = "local"
EOF
    if [ "$fresh" = 1 ] || [ ! -f "$db" ]; then
        rm -f "$db"
        (cd "$tree" && "$tool_venv/bin/cosmic-ray" init "$cfg" "$db" >/dev/null)
        echo "[mutation] $name: $(helper select "$db" "$funcs" "$sample" "$seed") ($module, $funcs)"
    fi
    left=""
    if [ "$deadline" -gt 0 ]; then left=$(( deadline - $(date -u +%s) )); fi
    echo "[mutation] $name: running ($tests; timeout ${t_out} s per mutant)"
    if [ -n "$left" ]; then
        (cd "$tree" && timeout --signal=INT "$left" nice -n 15 "$tool_venv/bin/cosmic-ray" exec "$cfg" "$db" >/dev/null 2>&1) \
            || { echo "[mutation] $name: stopped at --until $until"; stop_leftovers; }
    else
        (cd "$tree" && nice -n 15 "$tool_venv/bin/cosmic-ray" exec "$cfg" "$db" >/dev/null 2>&1)
    fi
    helper report "$db" "$name" "$out_dir/survivors-$name.txt"
done
echo "[mutation] results and survivors' diffs in $out_dir"
exit $status
