#!/usr/bin/env bash
# Judges a fleet's logs with GNU parallel: each job one `radd check --per-log` over a
# chunk of logs, its JSON lines (every alert, one "log" record per log, a "total") in
# OUT/<job number>.jsonl, GNU parallel's job log in OUT/joblog. Logs come on stdin, one
# per line:
#
#   find /srv/sd-cards -type f | examples/fleet/judge-logs.sh out
#
# Many hosts: name them (radd installed on each, the logs on a path they all see), e.g.
#   PARALLEL_HOSTS="2/pi@rack1,2/pi@rack2,:" examples/fleet/judge-logs.sh out
# (":" is this machine). Each job's radd uses the cores of the host it runs on.
# A log that alerted (exit 1) is a finished job; exit 2 (a log radd cannot read, the
# others of the chunk judged) fails the job, so the job log shows which chunks to look at.
set -euo pipefail
out=${1:?usage: judge-logs.sh OUT_DIR < list-of-logs}
radd=${RADD:-radd}
per_job=${LOGS_PER_JOB:-16}
mkdir -p "$out"
hosts=()
if [ -n "${PARALLEL_HOSTS:-}" ]; then
  hosts=(--sshlogin "$PARALLEL_HOSTS" --return "$out/{#}.jsonl" --cleanup)
fi
parallel --will-cite --joblog "$out/joblog" -N "$per_job" "${hosts[@]}" \
  "mkdir -p '$out'; '$radd' check --per-log --format jsonl --alerts-only {} > '$out/{#}.jsonl'; s=\$?; [ \$s -le 1 ] || exit \$s"
