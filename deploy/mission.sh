# Shared by deploy/bench.sh and deploy/replay.sh (sourced, not run): the processes of one mission.
# The caller sets BUILD, pushes the server's pid first into `pids`, then the robots', and calls
# mission_wait DIR ROBOT_DIR... then mission_stop DIR.

pids=()
stop_all() { for p in "${pids[@]}"; do kill -TERM "$p" 2>/dev/null || true; done; wait 2>/dev/null || true; pids=(); }

# A DDS domain no test or other mission on this host holds (the lock files of test/dds_domain.hpp);
# sets DOMAIN; the lock stays with this shell (and the processes it starts) until they exit.
reserve_domain() {
  local start=$((RANDOM % 220)) i d
  for ((i = 0; i < 220; i++)); do
    d=$((10 + (start + i) % 220))
    exec {DOMAIN_FD}>>"/tmp/colrio-dds-domain-$d.lock" || continue
    if flock -n "$DOMAIN_FD"; then DOMAIN=$d; return 0; fi
    exec {DOMAIN_FD}>&-
  done
  return 1
}

# Until every robot has written done.json: progress on stderr (keyframes per robot, real-time
# factor); exits the script when a process ended early. Args: the mission's dir, then each robot's
# output dir.
mission_wait() {
  local dir="$1"; shift
  local robot_dirs=("$@") start=$SECONDS
  while :; do
    local done_count=0 line="" r k
    for r in "${robot_dirs[@]}"; do
      [ -f "$r/done.json" ] && done_count=$((done_count + 1))
      k=0
      [ -f "$r/odometry.csv" ] && k=$(awk -F, 'NR == 1 { for (i = 1; i <= NF; i++) if ($i == "keyframe") c = i } NR > 1 && c && $c == 1 { n++ } END { print n + 0 }' "$r/odometry.csv")
      line+=" $(basename "$r"):${k:-0}"
    done
    local first="${robot_dirs[0]}" data_s="" rtf=""
    [ -f "$first/odometry.csv" ] && data_s=$(awk -F, 'NR == 2 { t0 = $1 } NR > 1 { t = $1 } END { if (NR > 1) print t - t0 }' "$first/odometry.csv")
    local elapsed=$((SECONDS - start))
    [ -n "$data_s" ] && [ "$elapsed" -gt 0 ] && rtf=$(awk -v d="$data_s" -v e="$elapsed" 'BEGIN{printf "%.2f", d/e}')
    printf '\rmission: %3ds, keyframes%s, real-time factor %s   ' "$elapsed" "$line" "${rtf:--}" >&2
    [ "$done_count" -ge "${#robot_dirs[@]}" ] && break
    local p
    for p in "${pids[@]}"; do
      if ! kill -0 "$p" 2>/dev/null; then
        echo >&2; echo "mission: a process exited early; see $dir/*.log" >&2; tail -n 5 "$dir"/*.log >&2; stop_all; exit 1
      fi
    done
    sleep 2
  done
  echo >&2
}

# Every keyframe sent must reach the server before it stops (reliable, transient local). Replayed
# faster than real time, the server can be minutes behind: wait while it takes keyframes, and give
# up only when it has taken none for a minute. Then stop the server and the robots; exits the
# script when one of them failed. Args: the mission's dir (its server/ holds keyframes.csv), then
# each robot's output dir.
mission_stop() {
  local dir="$1"; shift
  local sent; sent=$(python3 -c 'import json,sys; print(sum(json.load(open(f + "/done.json"))["keyframes_sent"] for f in sys.argv[1:]))' "$@")
  local idle=0 taken last=-1
  while taken=$(( $(wc -l < "$dir/server/keyframes.csv") - 1 )); [ "$taken" -lt "$sent" ] && [ $idle -lt 60 ]; do
    if [ "$taken" -gt "$last" ]; then idle=0; last=$taken; else idle=$((idle + 1)); fi
    printf '\rmission: server has taken %d of %d keyframes   ' "$taken" "$sent" >&2
    sleep 1
  done
  echo >&2
  sleep 3  # one more back-end update for the last keyframes
  local server="${pids[0]}"
  kill -TERM "$server"; wait "$server" || { echo "mission: central_server failed; see $dir/server.log" >&2; stop_all; exit 1; }
  local failed=0 p
  for p in "${pids[@]:1}"; do kill -TERM "$p" 2>/dev/null || true; wait "$p" || failed=1; done
  pids=()
  [ "$failed" = 0 ] || { echo "mission: a robot_node failed; see $dir/robot*.log" >&2; exit 1; }
}
