#!/usr/bin/env bash
# Run armlab's sharded sweeps on a real, single-node Slurm cluster set up by hand, and check them.
#
# Usage (as root, on Debian 12; no systemd needed, every daemon is started here by hand):
#   bash scripts/slurm_check.sh [ARMLAB_BIN [REPO_DIR]]
#   ARMLAB=path/to/armlab REPO_DIR=path/to/repo bash scripts/slurm_check.sh
# ARMLAB defaults to ./target/release/armlab (relative to REPO_DIR), REPO_DIR to the current
# directory. Every temporary file (keys aside) lives in one mktemp -d directory, kept on failure
# (or always with KEEP_TMP=1) and removed otherwise.
#
# Phases, each timed and reported:
#   1 install   Debian's slurm-wlm and munge (skipped when already installed); services are not
#               started by the packages (a policy-rc.d is put in place for the install if none).
#   2 cluster   munge key (created if absent), munged, a minimal slurm.conf in the temp dir,
#               slurmctld and slurmd as root in the background; waits for the node to be idle.
#   3 shards    sbatch --array=0-3 of sweeps/mass_error.toml, one shard per task; sweep-merge of
#               the shards must equal a single-process sweep (all columns but wall_s, steps_per_s).
#   4 cancel    a second array job of scripts/slurm_slow_sweep.toml with --mcap. armlab writes a
#               shard's sweep.json BEFORE its MCAP logs, so two tasks are cancelled (scancel
#               JOBID_TASK: SIGTERM, then SIGKILL after KillWait=30 s):
#               (a) one still simulating (no sweep.json yet): once the others finish, sweep-merge
#                   over all four shard dirs must exit non-zero and name that shard or its cases;
#               (b) one that has started writing its MCAP logs: the log it was writing must be a
#                   valid, finalised MCAP (armlab inspect exits 0, and the PyPI mcap reader finds
#                   the footer and summary). This needs armlab to finish the log on SIGTERM.
#   5 benchmark (only with SLURM_CHECK_BENCHMARK=1: not yet run in CI) `armlab benchmark --quick --shard i/4` as an array; one task cancelled mid-run
#               writes no shard, the merge then fails naming it, and after a rerun of that task
#               the merge is bit-identical to a single-process run.
# Exit status: 0 when every check passed, 1 when any failed (the summary names which).
# XFAIL_SIGTERM=1 turns a failure of 4(b) alone into an expected failure (exit 0, marked XFAIL),
# for a binary known not to handle SIGTERM yet.
set -uo pipefail

T_SCRIPT=$(date +%s.%N)
REPO_DIR=${2:-${REPO_DIR:-$PWD}}
REPO_DIR=$(cd "$REPO_DIR" && pwd) || { echo "slurm_check: no repo dir $REPO_DIR" >&2; exit 2; }
ARMLAB=${1:-${ARMLAB:-./target/release/armlab}}
case $ARMLAB in /*) ;; *) ARMLAB="$REPO_DIR/$ARMLAB" ;; esac
SWEEP=sweeps/mass_error.toml
SLOW_SWEEP=scripts/slurm_slow_sweep.toml
SHARDS=4
CTL_PORT=${SLURM_CHECK_CTL_PORT:-6817}
SLURMD_PORT=${SLURM_CHECK_SLURMD_PORT:-6818}
NODE_WAIT_S=${NODE_WAIT_S:-60}
JOB_WAIT_S=${JOB_WAIT_S:-300}

# ---------------------------------------------------------------------------------------------
# Reporting

PHASES=()   # "name|seconds|result"
CHECKS=()   # "PASS|FAIL|XFAIL|INFO name: detail"
FAILED=0
PHASE=""
PHASE_T0=0

now() { date +%s.%N; }
elapsed() { awk -v a="$1" -v b="$(now)" 'BEGIN { printf "%.1f", b - a }'; }
log() { printf '[%6ss] %s\n' "$(elapsed "$T_SCRIPT")" "$*"; }
phase_start() {
  PHASE=$1
  PHASE_T0=$(now)
  echo
  log "=== phase $PHASE"
}
phase_end() {
  local secs
  secs=$(elapsed "$PHASE_T0")
  PHASES+=("$PHASE|$secs|${1:-ok}")
  log "=== phase $PHASE done in ${secs}s (${1:-ok})"
  PHASE=""
}
pass() { CHECKS+=("PASS  $1"); log "PASS  $1"; }
fail() { CHECKS+=("FAIL  $1"); FAILED=1; log "FAIL  $1"; }
info() { CHECKS+=("INFO  $1"); log "INFO  $1"; }
# A failure that leaves nothing more to check: report it, and let the EXIT trap clean up.
die() {
  fail "$1"
  [[ -n $PHASE ]] && phase_end "ABORTED"
  exit 1
}

# ---------------------------------------------------------------------------------------------
# Cleanup: cancel our jobs, stop slurmd, slurmctld and munged (only the PIDs started here).

TMP=""
POLICY_RC_CREATED=0
PID_SLURMCTLD=""
PID_SLURMD=""
PID_MUNGED=""
JOBS=()

stop_pid() { # name pid: SIGTERM, wait up to 15 s, then SIGKILL
  local name=$1 pid=$2 i
  [[ -n $pid ]] && kill -0 "$pid" 2>/dev/null || return 0
  kill -TERM "$pid" 2>/dev/null
  for ((i = 0; i < 150; i++)); do
    kill -0 "$pid" 2>/dev/null || { wait "$pid" 2>/dev/null; log "stopped $name (pid $pid)"; return 0; }
    sleep 0.1
  done
  log "WARNING: $name (pid $pid) ignored SIGTERM for 15 s; sending SIGKILL"
  kill -KILL "$pid" 2>/dev/null
  wait "$pid" 2>/dev/null
}

dump_logs() {
  [[ -n $TMP && -d $TMP/log ]] || return 0
  local f
  for f in "$TMP"/log/*; do
    [[ -s $f ]] || continue
    echo "----- $f (last 40 lines)"
    tail -n 40 "$f"
  done
}

cleanup() {
  local rc=$? i
  trap - EXIT INT TERM
  set +e
  [[ -n $PHASE ]] && phase_end "INTERRUPTED (exit $rc)"
  echo
  log "=== cleanup"
  if ((${#JOBS[@]})) && [[ -n $PID_SLURMCTLD ]] && kill -0 "$PID_SLURMCTLD" 2>/dev/null; then
    scancel "${JOBS[@]}" 2>/dev/null
    for ((i = 0; i < 60; i++)); do # KillWait is 30 s; a job ignoring SIGTERM is gone by then
      [[ -z $(squeue -h -j "$(IFS=,; echo "${JOBS[*]}")" 2>/dev/null) ]] && break
      sleep 1
    done
    [[ -n $(squeue -h -j "$(IFS=,; echo "${JOBS[*]}")" 2>/dev/null) ]] &&
      log "WARNING: jobs ${JOBS[*]} still listed after 60 s"
  fi
  stop_pid slurmd "$PID_SLURMD"
  stop_pid slurmctld "$PID_SLURMCTLD"
  stop_pid munged "$PID_MUNGED"
  ((POLICY_RC_CREATED)) && rm -f /usr/sbin/policy-rc.d
  local left
  for ((i = 0; i < 50; i++)); do # a slurmstepd may take a moment to finish after its job
    # (one name per pgrep: it matches nothing for a pattern over 15 characters)
    left=$(for n in slurmstepd slurmd slurmctld; do pgrep -x "$n"; done | tr '\n' ' ')
    [[ -z $left ]] && break
    sleep 0.2
  done
  [[ -n $left ]] && log "WARNING: slurm processes still running (not started by this run?): $left"

  echo
  echo "================ slurm_check summary ================"
  printf '%-10s %8s  %s\n' phase seconds result
  local p
  for p in "${PHASES[@]}"; do
    IFS='|' read -r n s r <<<"$p"
    printf '%-10s %8s  %s\n' "$n" "$s" "$r"
  done
  printf '%-10s %8s\n' total "$(elapsed "$T_SCRIPT")"
  echo
  for p in "${CHECKS[@]}"; do echo "$p"; done
  ((rc == 0 && FAILED)) && rc=1
  if [[ -n $TMP ]]; then
    if ((rc != 0)) || [[ ${KEEP_TMP:-0} == 1 ]]; then
      echo "temp dir kept: $TMP"
    else
      rm -rf "$TMP"
    fi
  fi
  if ((rc == 0)); then echo "slurm_check: OK"; else echo "slurm_check: FAILED (exit $rc)"; fi
  exit "$rc"
}
trap cleanup EXIT
trap 'log "interrupted"; exit 130' INT TERM

[[ $(id -u) == 0 ]] || { echo "slurm_check: must run as root" >&2; exit 2; }
[[ -x $ARMLAB ]] || { echo "slurm_check: no armlab binary at $ARMLAB" >&2; exit 2; }
[[ -f $REPO_DIR/$SWEEP && -f $REPO_DIR/$SLOW_SWEEP ]] ||
  { echo "slurm_check: $REPO_DIR lacks $SWEEP or $SLOW_SWEEP" >&2; exit 2; }
TMP=$(mktemp -d -t slurm_check.XXXXXX)
chmod 711 "$TMP" # munged runs as the munge user and must reach its own dirs below
mkdir -p "$TMP"/{etc,log,run,state,spool,out,jobs}
log "armlab:   $ARMLAB ($("$ARMLAB" --version 2>&1))"
log "repo:     $REPO_DIR"
log "temp dir: $TMP"

# ---------------------------------------------------------------------------------------------
phase_start "1-install"

installed() { # all named Debian packages installed?
  local p
  for p; do
    [[ $(dpkg-query -W -f='${db:Status-Status}' "$p" 2>/dev/null) == installed ]] || return 1
  done
}
PKGS=(slurm-wlm munge)
if installed "${PKGS[@]}"; then
  log "already installed: ${PKGS[*]}"
else
  # In a container there is no init to start the packages' services, and they must not be
  # started anyway (this script starts its own): deny it, unless a policy-rc.d exists already.
  if [[ ! -e /usr/sbin/policy-rc.d ]]; then
    printf '#!/bin/sh\nexit 101\n' >/usr/sbin/policy-rc.d
    chmod 755 /usr/sbin/policy-rc.d
    POLICY_RC_CREATED=1
  fi
  export DEBIAN_FRONTEND=noninteractive
  log "apt-get update && apt-get install -y ${PKGS[*]}"
  apt-get -o DPkg::Lock::Timeout=300 update -q >"$TMP/log/apt-update.out" 2>&1 ||
    { tail -n 20 "$TMP/log/apt-update.out"; die "1-install: apt-get update failed"; }
  apt-get -o DPkg::Lock::Timeout=300 install -y -q --no-install-recommends "${PKGS[@]}" >"$TMP/log/apt-install.out" 2>&1 ||
    { tail -n 30 "$TMP/log/apt-install.out"; die "1-install: apt-get install ${PKGS[*]} failed"; }
  ((POLICY_RC_CREATED)) && { rm -f /usr/sbin/policy-rc.d; POLICY_RC_CREATED=0; }
  installed "${PKGS[@]}" || die "1-install: ${PKGS[*]} not installed after apt-get install"
fi
for cmd in munged munge unmunge slurmctld slurmd sbatch squeue sinfo scontrol scancel setpriv; do
  command -v "$cmd" >/dev/null || die "1-install: $cmd not found after install"
done
pass "1-install: $(slurmctld -V), munge $(dpkg-query -W -f='${Version}' munge)"
phase_end

# ---------------------------------------------------------------------------------------------
phase_start "2-cluster"

install -d -o munge -g munge -m 700 "$TMP/munge"      # munged's log, pid and seed
install -d -o munge -g munge -m 755 "$TMP/munge-sock" # munged wants its socket dir a+x

# Ports must be free: a second cluster on the same ports would answer instead of ours.
for port in "$CTL_PORT" "$SLURMD_PORT"; do
  if (exec 3<>"/dev/tcp/127.0.0.1/$port") 2>/dev/null; then
    die "2-cluster: port $port is already in use (another slurm?); set SLURM_CHECK_CTL_PORT / SLURM_CHECK_SLURMD_PORT"
  fi
done

# munge key: keep the machine's if there is one, else create it; munged insists on the
# ownership (its user) and mode (no group/other access) of the key and of /etc/munge.
KEY=/etc/munge/munge.key
[[ -d /etc/munge ]] || install -d -o munge -g munge -m 700 /etc/munge
if [[ ! -s $KEY ]]; then
  if command -v mungekey >/dev/null; then
    mungekey --create --keyfile="$KEY" || die "2-cluster: mungekey --create failed"
  else
    dd if=/dev/urandom of="$KEY" bs=1024 count=1 status=none || die "2-cluster: cannot write $KEY"
  fi
  chown munge:munge "$KEY" && chmod 400 "$KEY"
  log "created munge key $KEY"
fi

# munged as the munge user (setpriv execs, so $! is munged itself), with its socket, pid, log
# and seed in the temp dir: no clash with a munged the machine may already run.
MUNGE_SOCKET=$TMP/munge-sock/munge.socket
setpriv --reuid=munge --regid=munge --init-groups -- munged --foreground \
  --socket="$MUNGE_SOCKET" --pid-file="$TMP/munge/munged.pid" \
  --log-file="$TMP/munge/munged.log" --seed-file="$TMP/munge/munged.seed" \
  >"$TMP/log/munged.out" 2>&1 &
PID_MUNGED=$!
for ((i = 0; i < 50; i++)); do [[ -S $MUNGE_SOCKET ]] && break; sleep 0.1; done
if ! munge -n --socket="$MUNGE_SOCKET" 2>/dev/null | unmunge --socket="$MUNGE_SOCKET" >/dev/null 2>&1; then
  cat "$TMP/log/munged.out" "$TMP/munge/munged.log" 2>/dev/null
  die "2-cluster: munged did not start or munge -n | unmunge failed"
fi
log "munged up (pid $PID_MUNGED), munge -n | unmunge ok"

# slurm.conf. The node is addressed by 127.0.0.1 (NodeAddr, and the address in SlurmctldHost),
# so nothing depends on the host name resolving; the names must still be the short host name,
# which is how slurmctld and slurmd recognise themselves.
HOST=$(hostname -s)
CPUS=$(nproc)
MEM_MB=$(awk '/^MemTotal:/ { printf "%d", $2 / 1024 / 2 }' /proc/meminfo) # half: never above the real
((MEM_MB > 0)) || MEM_MB=1000
# The socket/core layout as slurmd sees it, when it agrees with nproc (else CPUs alone).
TOPO=$(slurmd -C 2>/dev/null | head -n 1 |
  awk -v n="$CPUS" '{ t = ""; for (i = 1; i <= NF; i++) { if ($i == "CPUs=" n) ok = 1;
         if ($i ~ /^(Boards|SocketsPerBoard|CoresPerSocket|ThreadsPerCore)=/) t = t " " $i }
       if (ok) print t }')
mkdir -p "$TMP/spool/slurmd.$HOST"
CONF=$TMP/etc/slurm.conf
cat >"$CONF" <<EOF
# Written by scripts/slurm_check.sh: a single-node cluster for one check run.
ClusterName=armlabci
SlurmctldHost=$HOST(127.0.0.1)
SlurmctldPort=$CTL_PORT
SlurmdPort=$SLURMD_PORT
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$MUNGE_SOCKET
StateSaveLocation=$TMP/state
SlurmdSpoolDir=$TMP/spool/slurmd.%n
SlurmctldPidFile=$TMP/run/slurmctld.pid
SlurmdPidFile=$TMP/run/slurmd.%n.pid
SlurmctldLogFile=$TMP/log/slurmctld.log
SlurmdLogFile=$TMP/log/slurmd.log
SlurmctldDebug=info
SlurmdDebug=info
# No cgroups: plain /proc process tracking, no task binding or confinement.
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
MpiDefault=none
SwitchType=switch/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
ReturnToService=2
# Time for a cancelled task to finish its logs between SIGTERM and SIGKILL.
KillWait=30
# Keep finished jobs visible to scontrol for the whole run.
MinJobAge=3600
InactiveLimit=0
MailProg=/bin/true
NodeName=$HOST NodeAddr=127.0.0.1 NodeHostname=$HOST CPUs=$CPUS$TOPO RealMemory=$MEM_MB State=UNKNOWN
PartitionName=check Nodes=$HOST Default=YES MaxTime=60 State=UP
EOF
export SLURM_CONF=$CONF # every client command (sbatch, squeue, ...) reads this conf

slurmctld -D -c -i -f "$CONF" >"$TMP/log/slurmctld.out" 2>&1 &
PID_SLURMCTLD=$!
slurmd -D -c -f "$CONF" -N "$HOST" >"$TMP/log/slurmd.out" 2>&1 &
PID_SLURMD=$!
log "slurmctld pid $PID_SLURMCTLD, slurmd pid $PID_SLURMD; waiting up to ${NODE_WAIT_S}s for node $HOST to be idle"
state=""
for ((i = 0; i < NODE_WAIT_S * 2; i++)); do
  kill -0 "$PID_SLURMCTLD" 2>/dev/null || { dump_logs; die "2-cluster: slurmctld exited"; }
  kill -0 "$PID_SLURMD" 2>/dev/null || { dump_logs; die "2-cluster: slurmd exited"; }
  state=$(sinfo -h -n "$HOST" -o %T 2>/dev/null | head -n 1)
  [[ $state == idle ]] && break
  sleep 0.5
done
if [[ $state != idle ]]; then
  sinfo -N -l 2>&1
  sinfo -R 2>&1
  dump_logs
  die "2-cluster: node $HOST not idle after ${NODE_WAIT_S}s (state '${state:-none}')"
fi
sinfo
pass "2-cluster: node $HOST idle (CPUs=$CPUS$TOPO RealMemory=$MEM_MB)"
phase_end

# ---------------------------------------------------------------------------------------------
# Helpers for jobs

# make_job_script FILE SWEEP_FILE OUT [EXTRA ARGS...]: one shard per array task, run from the repo.
make_job_script() {
  local file=$1 sweep=$2 out=$3
  shift 3
  {
    echo '#!/bin/bash'
    echo 'set -eu'
    printf 'cd %q\n' "$REPO_DIR"
    echo 'echo "task ${SLURM_ARRAY_TASK_ID} of job ${SLURM_ARRAY_JOB_ID} on $(hostname) pid $$"'
    # exec: the signals that scancel sends reach armlab itself.
    printf 'exec %q sweep %q --threads 1 --shard "${SLURM_ARRAY_TASK_ID}/%d" --out-dir %q' \
      "$ARMLAB" "$sweep" "$SHARDS" "$out"
    echo -n '/shard_${SLURM_ARRAY_TASK_ID}'
    for a; do printf ' %q' "$a"; done
    echo
  } >"$file"
  chmod +x "$file"
}

# submit NAME SCRIPT: prints the job id
submit() {
  sbatch --parsable --job-name="$1" --array=0-$((SHARDS - 1)) --ntasks=1 --cpus-per-task=1 \
    --time=30 --chdir="$REPO_DIR" --output="$TMP/jobs/%x_%A_%a.out" "$2" | cut -d';' -f1
}

# task_states JOB: "TASK STATE" lines for the tasks of an array job that squeue still lists
task_states() { squeue -h -r -j "$1" -o '%K %T' 2>/dev/null; }

# wait_gone JOB SECONDS [TASKS...]: wait until squeue lists none of the job's (given) tasks
wait_gone() {
  local job=$1 secs=$2 i out
  shift 2
  for ((i = 0; i < secs * 2; i++)); do
    out=$(squeue -h -r -j "$job" -o '%K' 2>&1) || { log "squeue failed: $out"; return 2; }
    if (($#)); then
      out=$(grep -xF -f <(printf '%s\n' "$@") <<<"$out")
    fi
    [[ -z $out ]] && return 0
    sleep 0.5
  done
  return 1
}

# final_state JOB TASK: "STATE EXITCODE" of a finished task, from scontrol (no accounting needed)
final_state() {
  scontrol -o show job "${1}_${2}" 2>/dev/null |
    awk '{ s = ""; e = ""; for (i = 1; i <= NF; i++) { if ($i ~ /^JobState=/) s = substr($i, 10);
           if ($i ~ /^ExitCode=/) e = substr($i, 10) } print s, e; exit }'
}

# proj CSV: the CSV without the wall_s and steps_per_s columns (found by name in the header)
proj() {
  awk -F, 'NR == 1 { for (i = 1; i <= NF; i++) if ($i == "wall_s" || $i == "steps_per_s") drop[i] = 1;
                     if (length(drop) != 2) { print "missing wall_s or steps_per_s column" > "/dev/stderr"; exit 3 } }
           { line = ""; sep = ""; for (i = 1; i <= NF; i++) if (!(i in drop)) { line = line sep $i; sep = "," } print line }' "$1"
}

# ---------------------------------------------------------------------------------------------
phase_start "3-shards"

OUT=$TMP/out/mass_error
mkdir -p "$OUT"
make_job_script "$TMP/jobs/mass_error.sh" "$SWEEP" "$OUT"
JOB=$(submit mass_error "$TMP/jobs/mass_error.sh") || die "3-shards: sbatch failed"
[[ $JOB =~ ^[0-9]+$ ]] || die "3-shards: sbatch gave no job id ('$JOB')"
JOBS+=("$JOB")
log "submitted job $JOB (array 0-$((SHARDS - 1))): $(cat "$TMP/jobs/mass_error.sh" | tail -n 1)"
wait_gone "$JOB" "$JOB_WAIT_S"
case $? in
  0) ;;
  1) squeue -r -j "$JOB"; dump_logs; die "3-shards: job $JOB not finished after ${JOB_WAIT_S}s" ;;
  *) dump_logs; die "3-shards: cannot query job $JOB" ;;
esac
bad=0
for ((t = 0; t < SHARDS; t++)); do
  st=$(final_state "$JOB" "$t")
  log "task ${JOB}_$t: $st; $(ls "$OUT/shard_$t" 2>/dev/null | tr '\n' ' ')"
  if [[ $st != "COMPLETED 0:0" ]]; then
    bad=1
    echo "----- job output of task $t"; cat "$TMP"/jobs/mass_error_"${JOB}"_"$t".out 2>/dev/null
  fi
done
((bad)) && { dump_logs; die "3-shards: not every array task of job $JOB COMPLETED with exit 0"; }
pass "3-shards: job $JOB, all $SHARDS array tasks COMPLETED 0:0"

(cd "$REPO_DIR" && "$ARMLAB" sweep-merge "$OUT"/shard_* --out-dir "$OUT/merged" >"$TMP/log/merge.out" 2>&1) ||
  { cat "$TMP/log/merge.out"; die "3-shards: sweep-merge of the shards failed"; }
t1=$(now)
(cd "$REPO_DIR" && "$ARMLAB" sweep "$SWEEP" --out-dir "$OUT/single" >"$TMP/log/single.out" 2>&1) ||
  { cat "$TMP/log/single.out"; die "3-shards: single-process sweep failed"; }
log "single-process sweep took $(elapsed "$t1")s"
proj "$OUT/merged/sweep.csv" >"$OUT/merged.proj" || die "3-shards: cannot read merged sweep.csv"
proj "$OUT/single/sweep.csv" >"$OUT/single.proj" || die "3-shards: cannot read single sweep.csv"
rows=$(($(wc -l <"$OUT/single.proj") - 1))
((rows > 0)) || die "3-shards: single-process sweep.csv has no rows"
if ! diff -u "$OUT/single.proj" "$OUT/merged.proj" >"$OUT/diff.txt"; then
  head -n 40 "$OUT/diff.txt"
  die "3-shards: merged sweep.csv differs from the single-process one (beyond wall_s, steps_per_s)"
fi
pass "3-shards: merged sweep.csv == single-process sweep.csv ($rows cases; wall_s and steps_per_s ignored)"
phase_end

# ---------------------------------------------------------------------------------------------
phase_start "4-cancel"

# The MCAP checker: the PyPI mcap reader and its protobuf decoder (armlab's /events are protobuf), installed into the temp dir if missing (pip's --target
# skips the externally-managed check of Debian's python). Optional: armlab inspect also checks.
PYMCAP=0
if ! python3 -m pip --version >/dev/null 2>&1; then
  log "no python3 with pip: apt-get install -y python3 python3-pip"
  DEBIAN_FRONTEND=noninteractive apt-get -o DPkg::Lock::Timeout=300 install -y -q --no-install-recommends python3 python3-pip \
    >"$TMP/log/apt-python.out" 2>&1 || tail -n 5 "$TMP/log/apt-python.out"
fi
if command -v python3 >/dev/null; then
  if python3 -c 'import mcap, mcap_protobuf' 2>/dev/null; then
    PYMCAP=1
  else
    if python3 -m pip install --quiet --disable-pip-version-check --target "$TMP/py" mcap mcap-protobuf-support==0.6.0 >"$TMP/log/pip.out" 2>&1; then
      export PYTHONPATH=$TMP/py${PYTHONPATH:+:$PYTHONPATH}
      PYMCAP=1
    else
      tail -n 5 "$TMP/log/pip.out"
    fi
  fi
fi
((PYMCAP)) || info "4-cancel: the PyPI mcap reader is not available; only armlab inspect checks the log"

SOUT=$TMP/out/slow
mkdir -p "$SOUT"
# --batch 2: a shard's 4 cases run as two rapier worlds of two, one after the other, so there is a
# moment when the first two logs are finished and the next two are being written.
SLOW_BATCH=2
make_job_script "$TMP/jobs/slow.sh" "$SLOW_SWEEP" "$SOUT" --mcap --batch "$SLOW_BATCH"
SJOB=$(submit slow "$TMP/jobs/slow.sh") || die "4-cancel: sbatch failed"
[[ $SJOB =~ ^[0-9]+$ ]] || die "4-cancel: sbatch gave no job id ('$SJOB')"
JOBS+=("$SJOB")
log "submitted job $SJOB (array 0-$((SHARDS - 1))) of $SLOW_SWEEP with --mcap"

# Poll: cancel A, the first RUNNING task still in its first world (no finished .mcap: each log is
# written as X.mcap.<pid>.<n>.partial while its case runs and renamed when it ends; sweep.json comes last);
# then B, the first other RUNNING task with finished logs and logs still being written.
A=""
B=""
B_MCAP=""
for ((i = 0; i < JOB_WAIT_S * 5; i++)); do
  while read -r task st; do
    [[ $st == RUNNING && $task =~ ^[0-9]+$ ]] || continue
    d=$SOUT/shard_$task
    if [[ -z $A && ! -e $d/sweep.json && -z $(compgen -G "$d/*.mcap") ]]; then
      scancel "${SJOB}_$task" || die "4-cancel: scancel ${SJOB}_$task failed"
      A=$task
      log "cancelled task ${SJOB}_$A while it was simulating (no sweep.json, no .mcap yet)"
    # The first world's logs all finished (not merely one of them: its other case may be in its
    # last moments), and the second world's being written.
    elif [[ -z $B && $task != "$A" ]] && (($(compgen -G "$d/*.mcap" | wc -l) >= SLOW_BATCH)) &&
      compgen -G "$d/*.mcap.*.partial" >/dev/null; then
      B_PARTIAL=$(ls "$d"/*.mcap.*.partial | sort | head -n 1) # a log being written
      B_MCAP=${B_PARTIAL%.*.*.partial}                       # X.mcap.<pid>.<n>.partial -> X.mcap
      B_SIZE=$(stat -c %s "$B_PARTIAL")
      scancel "${SJOB}_$task" || die "4-cancel: scancel ${SJOB}_$task failed"
      B=$task
      T_CANCEL_B=$(now)
      log "cancelled task ${SJOB}_$B while writing $(basename "$B_MCAP") ($B_SIZE bytes so far); its dir: $(ls "$d" | tr '\n' ' ')"
    fi
  done < <(task_states "$SJOB")
  [[ -n $A && -n $B ]] && break
  [[ -z $(task_states "$SJOB") ]] && break
  sleep 0.2
done
[[ -n $A && -n $B ]] || { squeue -r -j "$SJOB"; dump_logs; die "4-cancel: could not catch two running tasks to cancel (A='$A' B='$B') within ${JOB_WAIT_S}s"; }

# Wait for B to be gone (it may take up to KillWait to finish its log), then for the others.
wait_gone "$SJOB" 60 "$B" || die "4-cancel: cancelled task ${SJOB}_$B still running 60 s after scancel"
log "task ${SJOB}_$B gone $(elapsed "$T_CANCEL_B")s after scancel; final state: $(final_state "$SJOB" "$B")" \
    "(exit code N:15 = killed by SIGTERM, N:9 = SIGKILL after KillWait)"
wait_gone "$SJOB" "$JOB_WAIT_S" || die "4-cancel: job $SJOB not finished after ${JOB_WAIT_S}s"
others_ok=1
for ((t = 0; t < SHARDS; t++)); do
  st=$(final_state "$SJOB" "$t")
  log "task ${SJOB}_$t: $st; $(ls "$SOUT/shard_$t" 2>/dev/null | tr '\n' ' ')"
  if [[ $t != "$A" && $t != "$B" && $st != "COMPLETED 0:0" ]]; then
    others_ok=0
    cat "$TMP"/jobs/slow_"${SJOB}"_"$t".out 2>/dev/null
  fi
done

# (a) the merge must refuse the incomplete set of shards and say what is missing.
if ((!others_ok)); then
  fail "4a-merge: the uncancelled tasks did not all COMPLETE, so the merge check means nothing"
else
  dirs=()
  for ((t = 0; t < SHARDS; t++)); do dirs+=("$SOUT/shard_$t"); done
  (cd "$REPO_DIR" && "$ARMLAB" sweep-merge "${dirs[@]}" --out-dir "$SOUT/merged") >"$TMP/log/merge_cancel.out" 2>&1
  rc=$?
  msg=$(grep -v '^$' "$TMP/log/merge_cancel.out" | tail -n 3)
  log "sweep-merge over all $SHARDS shard dirs: exit $rc: $msg"
  # Names a cancelled shard: A (cancelled before writing anything) or B (cancelled while
  # writing a log; a stopped sweep writes no sweep.json, so B's shard is missing too).
  named=0
  grep -q -e "shard_$A" -e "shard_$B" <<<"$msg" && named=1
  if ((rc != 0 && named)); then
    pass "4a-merge: sweep-merge exits $rc and names a cancelled shard ($A or $B): $msg"
  else
    fail "4a-merge: sweep-merge with shards $A and $B cancelled exited $rc; expected non-zero naming shard_$A or shard_$B: $msg"
  fi
  # The same with only the sweep.json files that exist: both cancelled shards reported missing.
  (cd "$REPO_DIR" && "$ARMLAB" sweep-merge "$SOUT"/shard_*/sweep.json) >"$TMP/log/merge_cancel2.out" 2>&1
  rc=$?
  msg=$(grep -v '^$' "$TMP/log/merge_cancel2.out" | tail -n 1)
  if ((rc != 0)) && grep -q "$A/$SHARDS" <<<"$msg" && grep -q "$B/$SHARDS" <<<"$msg" && grep -q missing <<<"$msg"; then
    pass "4a-merge: sweep-merge of the present sweep.json files exits $rc naming both cancelled shards: $msg"
  else
    fail "4a-merge: sweep-merge of the present sweep.json files exited $rc; expected shards $A/$SHARDS and $B/$SHARDS missing: $msg"
  fi
  if [[ -e "$SOUT/shard_$B/sweep.json" ]]; then
    fail "4a-merge: task $B, stopped by SIGTERM, wrote a sweep.json of part of its shard"
  fi
fi

# (b) the log that B was writing when cancelled must be a finalised MCAP under its final name,
# ending with the "interrupted" event, and no partial log may be left.
bfile=$(basename "$B_MCAP")
b_ok=1
if compgen -G "$SOUT/shard_$B/*.partial" >/dev/null; then
  b_ok=0
  log "task $B left partial logs: $(ls "$SOUT/shard_$B"/*.partial | tr '\n' ' ')"
fi
if [[ ! -e $B_MCAP ]]; then
  b_ok=0
  log "$bfile was not finalised: $(ls "$SOUT/shard_$B" | tr '\n' ' ')"
fi
log "checking $bfile: $(stat -c %s "$B_MCAP" 2>/dev/null) bytes (its partial was $B_SIZE when task $B was cancelled)"
out=$("$ARMLAB" inspect "$B_MCAP" 2>&1)
rc=$?
if ((rc == 0)); then
  log "armlab inspect $bfile: exit 0"
else
  b_ok=0
  log "armlab inspect $bfile: exit $rc: $(tail -n 2 <<<"$out" | tr '\n' ' ')"
fi
if ((PYMCAP)); then
  out=$(python3 - "$B_MCAP" 2>&1 <<'PY'
import sys
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory
path = sys.argv[1]
with open(path, "rb") as f:
    data = f.read()
magic = b"\x89MCAP0\r\n"
print(f"{len(data)} bytes, header magic {data[:8] == magic}, footer magic {data[-8:] == magic};")
try:
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    if summary is None or summary.statistics is None:
        sys.exit("no summary section (statistics) found via the footer")
    st = summary.statistics
    with open(path, "rb") as f:
        n = sum(1 for _ in make_reader(f).iter_messages())
except Exception as e:  # a truncated file fails in many ways; name the way
    sys.exit(f"unreadable: {type(e).__name__}: {e}")
if n != st.message_count:
    sys.exit(f"read {n} messages, the statistics say {st.message_count}")
with open(path, "rb") as f:
    reader = make_reader(f, decoder_factories=[DecoderFactory()])
    events = [m for _, _, _, m in reader.iter_decoded_messages(topics=["/events"])]
last = events[-1].kind if events else None
if last != "interrupted":
    sys.exit(f"the last event is {last!r}, not 'interrupted'")
print(f"summary: {st.message_count} messages on {st.channel_count} channels, all read back; last event 'interrupted'")
PY
)
  rc=$?
  log "PyPI mcap reader on $bfile: exit $rc: $(tr '\n' ' ' <<<"$out")"
  ((rc == 0)) || b_ok=0
fi
for f in "$SOUT/shard_$B"/*.mcap; do # for the record: B's other logs, finished before or at the cancel
  [[ $f == "$B_MCAP" ]] && continue
  "$ARMLAB" inspect "$f" >/dev/null 2>&1 && r=ok || r="NOT valid"
  log "   (other log of task $B: $(basename "$f"): $r)"
  [[ $r == ok ]] || b_ok=0
done
if ((b_ok)); then
  pass "4b-mcap: $bfile, being written when task $B was cancelled, is a finalised MCAP"
elif [[ ${XFAIL_SIGTERM:-0} == 1 ]]; then
  CHECKS+=("XFAIL 4b-mcap: $bfile, being written when task $B was cancelled, is not a finalised MCAP (XFAIL_SIGTERM=1)")
  log "XFAIL 4b-mcap: $bfile is not a finalised MCAP (expected: XFAIL_SIGTERM=1)"
else
  fail "4b-mcap: $bfile, being written when task $B was cancelled (SIGTERM), is not a finalised MCAP"
fi
scancel "$SJOB" 2>/dev/null # the rest of the job, should anything be left
phase_end "$( ((b_ok)) && echo ok || echo "4b failed")"

# ---------------------------------------------------------------------------------------------
if [[ ${SLURM_CHECK_BENCHMARK:-0} == 1 ]]; then
phase_start "5-benchmark"
# A benchmark sharded over an array: four tasks of `armlab benchmark --quick --shard i/4`; task 3
# is cancelled while it runs (it must write no shard file), the merge over all four must fail
# naming shard 3/4, and once task 3 is run again on its own the merge must be bit-identical to a
# single-process run.
BOUT=$TMP/out/bench
mkdir -p "$BOUT"
make_bench_script() {
  {
    echo '#!/bin/bash'
    echo 'set -eu'
    printf 'cd %q\n' "$REPO_DIR"
    printf 'exec %q benchmark benchmarks/v1.toml --quick --shard "${SLURM_ARRAY_TASK_ID}/%d" --out-dir %q' \
      "$ARMLAB" "$SHARDS" "$BOUT"
    echo '/shard_${SLURM_ARRAY_TASK_ID}'
  } >"$1"
  chmod +x "$1"
}
make_bench_script "$TMP/jobs/bench.sh"
BJOB=$(submit bench "$TMP/jobs/bench.sh") || die "5-benchmark: sbatch failed"
[[ $BJOB =~ ^[0-9]+$ ]] || die "5-benchmark: sbatch gave no job id ('$BJOB')"
JOBS+=("$BJOB")
LAST=$((SHARDS - 1))
for ((i = 0; i < 240; i++)); do
  [[ $(task_states "$BJOB" | awk -v t="$LAST" '$1 == t { print $2 }') == RUNNING ]] && break
  sleep 0.5
done
sleep 2
scancel "${BJOB}_$LAST" || die "5-benchmark: scancel ${BJOB}_$LAST failed"
wait_gone "$BJOB" "$JOB_WAIT_S" || { dump_logs; die "5-benchmark: job $BJOB not finished"; }
log "task ${BJOB}_$LAST after scancel: $(final_state "$BJOB" "$LAST")"
if compgen -G "$BOUT/shard_$LAST/benchmark-shard-*" >/dev/null; then
  fail "5-benchmark: the cancelled task wrote a shard file"
else
  pass "5-benchmark: the cancelled task ${BJOB}_$LAST wrote no shard file"
fi
for ((t = 0; t < LAST; t++)); do
  st=$(final_state "$BJOB" "$t")
  [[ $st == "COMPLETED 0:0" ]] || { cat "$TMP"/jobs/bench_"${BJOB}"_"$t".out; die "5-benchmark: task $t ended $st"; }
done
dirs=()
for ((t = 0; t < SHARDS; t++)); do dirs+=("$BOUT/shard_$t"); done
(cd "$REPO_DIR" && "$ARMLAB" benchmark-merge "${dirs[@]}" --out-dir "$BOUT/merged") >"$TMP/log/bench_merge.out" 2>&1
rc=$?
msg=$(tail -n 1 "$TMP/log/bench_merge.out")
if ((rc != 0)) && [[ $msg == *"shard_$LAST"* || $msg == *"$LAST/$SHARDS"* ]]; then
  pass "5-benchmark: benchmark-merge without shard $LAST exits $rc and names it: $msg"
else
  fail "5-benchmark: benchmark-merge without shard $LAST exited $rc: $msg"
fi
BJOB2=$(sbatch --parsable --job-name=bench_again --array="$LAST" --ntasks=1 --cpus-per-task=1 --time=30 \
  --chdir="$REPO_DIR" --output="$TMP/jobs/%x_%A_%a.out" "$TMP/jobs/bench.sh" | cut -d';' -f1) ||
  die "5-benchmark: sbatch of the rerun failed"
JOBS+=("$BJOB2")
wait_gone "$BJOB2" "$JOB_WAIT_S" || die "5-benchmark: the rerun of task $LAST did not finish"
[[ $(final_state "$BJOB2" "$LAST") == "COMPLETED 0:0" ]] || die "5-benchmark: the rerun of task $LAST failed"
(cd "$REPO_DIR" && "$ARMLAB" benchmark-merge "${dirs[@]}" --out-dir "$BOUT/merged") >"$TMP/log/bench_merge2.out" 2>&1 ||
  { cat "$TMP/log/bench_merge2.out"; die "5-benchmark: benchmark-merge after the rerun failed"; }
(cd "$REPO_DIR" && "$ARMLAB" benchmark benchmarks/v1.toml --quick --out-dir "$BOUT/single") >"$TMP/log/bench_single.out" 2>&1 ||
  die "5-benchmark: the single-process benchmark failed"
if cmp -s "$BOUT/merged/results.json" "$BOUT/single/results.json"; then
  pass "5-benchmark: the merge of the four array tasks is bit-identical to the single-process run"
else
  fail "5-benchmark: the merged results.json differs from the single-process one"
fi
phase_end

fi

((FAILED)) && exit 1
exit 0
