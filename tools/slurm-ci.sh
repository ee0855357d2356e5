# slurm-ci.sh -- a throwaway single-node SLURM 22.05 cluster on loopback, for CI (Debian 12, root).
# Source it from bash:   . tools/slurm-ci.sh; trap slurm_down EXIT; slurm_install; slurm_up
#                        JID=$(sbatch --parsable ...); slurm_wait "$JID" 600
# Config, state, spool, logs and a private munge key+socket all live in $SLURM_CI_DIR; nothing
# under /etc is read or written, so it cannot clash with (or break) a real SLURM on the machine.
# Clients (sbatch, squeue, and whatever they start) find the cluster through the exported SLURM_CONF.
# Adapted from the tested recipe the project was given (recipes/slurm-ci.sh); safe under `set -euo pipefail`.

SLURM_CI_DIR=${SLURM_CI_DIR:-/tmp/rle-slurm-ci}  # short: unix socket paths inside must stay < 108 chars
SLURM_CI_CTLD_PORT=${SLURM_CI_CTLD_PORT:-16817}  # first choice; the next free port is used if taken
SLURM_CI_D_PORT=${SLURM_CI_D_PORT:-16818}
SLURM_CI_CPUS=${SLURM_CI_CPUS:-}                 # default nproc; more than nproc overcommits slots
SLURM_CI_KEEP=${SLURM_CI_KEEP:-}                 # non-empty: slurm_down leaves $SLURM_CI_DIR for post-mortems

_sci_log() { echo "[slurm-ci $(date +%T)] $*" >&2; }

slurm_install() {
  local p missing=()
  for p in slurmctld slurmd slurm-client munge; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q 'ok installed' || missing+=("$p")
  done
  [ ${#missing[@]} -eq 0 ] && return 0
  _sci_log "installing ${missing[*]}"
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
}

# True if process dir $1 belongs to the cluster in $SLURM_CI_DIR: the daemons name it on their command
# line (slurmctld/slurmd -f, munged --key-file, the batch script in the spool), and job tasks carry
# our SLURM_CONF plus a SLURM_JOB_ID. (Open files are checked by the caller in one `find`.)
_sci_tied() {
  local a conf=0 job=0 d=$SLURM_CI_DIR
  while IFS= read -r -d '' a; do case $a in *"$d/"*) return 0 ;; esac; done 2>/dev/null <"$1/cmdline" || true
  while IFS= read -r -d '' a; do
    case $a in "SLURM_CONF=$d/slurm.conf") conf=1 ;; SLURM_JOB_ID=*) job=1 ;; esac
  done 2>/dev/null <"$1/environ" || true
  [ $conf = 1 ] && [ $job = 1 ]
}

# Every process of a cluster in $SLURM_CI_DIR, found from /proc rather than pid files, so that
# daemons and orphaned tasks of a run whose directory was deleted or whose shell was killed are found
# too. Never this shell or its ancestors (they may carry SLURM_CONF or sit in the directory).
_sci_pids() {
  local p pid stat ppid keep=" " fds
  pid=$BASHPID
  while [ "${pid:-0}" -gt 1 ]; do
    keep+="$pid "
    read -r stat 2>/dev/null </proc/"$pid"/stat || break
    read -r _ ppid _ <<<"${stat##*) }"; pid=$ppid
  done
  # slurmstepd has nothing of ours on its command line, but keeps slurmd.log open
  fds=" $({ find /proc/[0-9]*/fd -maxdepth 1 -lname "$SLURM_CI_DIR/*" -printf '%h\n' 2>/dev/null || true; } |
          sed -n 's|^/proc/\([0-9]*\)/fd$|\1|p' | sort -u | tr '\n' ' ') "
  for p in /proc/[0-9]*; do
    pid=${p#/proc/}
    case $keep in *" $pid "*) continue ;; esac
    case $fds in *" $pid "*) echo "$pid"; continue ;; esac
    _sci_tied "$p" && echo "$pid"
  done
  return 0
}

_sci_port_busy() { (exec 3<>"/dev/tcp/127.0.0.1/$1") 2>/dev/null; }
_sci_free_port() { local p=$1; while _sci_port_busy "$p"; do p=$((p + 1)); done; echo "$p"; }

_sci_down() {
  local d=$SLURM_CI_DIR i pids comm
  # cancel first so that slurmd, not our SIGKILL, ends the tasks (they get SIGTERM, KillWait later KILL)
  if [ -f "$d/slurm.conf" ] && SLURM_CONF="$d/slurm.conf" timeout 5 scontrol ping 2>/dev/null | grep -q 'is UP'; then
    SLURM_CONF="$d/slurm.conf" scancel --user="$(id -un)" >/dev/null 2>&1
    for i in $(seq 1 100); do
      [ -z "$(SLURM_CONF="$d/slurm.conf" timeout 5 squeue -h -o %i 2>/dev/null)" ] && break; sleep 0.1
    done
  fi
  pids=$(_sci_pids)
  if [ -n "$pids" ]; then
    for i in $pids; do
      comm=; read -r comm 2>/dev/null </proc/"$i"/comm
      # slurmstepd ignores SIGTERM by design; one still here outlived its job or its slurmd
      if [ "$comm" = slurmstepd ]; then kill -KILL "$i"; else kill -TERM "$i"; fi 2>/dev/null
    done
    for i in $(seq 1 100); do pids=$(_sci_pids); [ -z "$pids" ] && break; sleep 0.1; done
    if [ -n "$pids" ]; then
      _sci_log "SIGKILL to what ignored SIGTERM:"; for i in $pids; do ps -o pid=,args= -p "$i" >&2; done
      # shellcheck disable=SC2086 # one word per pid
      kill -KILL $pids 2>/dev/null
    fi
  fi
  # only ever delete a directory slurm_up made (the marker), whatever SLURM_CI_DIR says
  [ -n "$SLURM_CI_KEEP" ] || { [ -f "$d/.slurm-ci" ] && rm -rf "$d"; }
}

# Always completes, whatever failed: called as part of an || list, _sci_down runs with errexit off.
slurm_down() {
  _sci_down || true
  unset SLURM_CONF
  return 0
}

slurm_up() {
  local d=$SLURM_CI_DIR host ncpu mem i t0=$SECONDS ctld_port d_port
  case $d in /?*) ;; *) _sci_log "SLURM_CI_DIR must be an absolute path, not '$d'"; return 1 ;; esac
  [ ${#d} -le 60 ] || { _sci_log "SLURM_CI_DIR too long for unix sockets: $d"; return 1; }
  host=$(hostname -s); ncpu=${SLURM_CI_CPUS:-$(nproc)}
  mem=$(awk '/^MemTotal:/ {print int($2 / 2048)}' /proc/meminfo)  # below the real size, or slurmd drains the node
  slurm_down                                     # daemons and tasks of an earlier run in this directory
  if [ -e "$d" ] && [ ! -f "$d/.slurm-ci" ] && [ -n "$(ls -A "$d")" ]; then
    _sci_log "$d exists and was not made by slurm_up; not touching it"; return 1
  fi
  rm -rf "$d"                                    # a kept (SLURM_CI_KEEP) earlier run's state and logs
  mkdir -p "$d"/state "$d"/spool "$d"/munge/sock
  chmod 0755 "$d" "$d/munge" "$d/munge/sock"    # munged insists on o+x for its socket directory
  : >"$d/.slurm-ci"
  # a port still taken now belongs to someone else (another cluster): move aside rather than fail
  ctld_port=$(_sci_free_port "$SLURM_CI_CTLD_PORT")
  d_port=$(_sci_free_port "$SLURM_CI_D_PORT")
  [ "$d_port" != "$ctld_port" ] || d_port=$(_sci_free_port $((ctld_port + 1)))
  [ "$ctld_port.$d_port" = "$SLURM_CI_CTLD_PORT.$SLURM_CI_D_PORT" ] ||
    _sci_log "ports $SLURM_CI_CTLD_PORT/$SLURM_CI_D_PORT taken, using $ctld_port/$d_port"

  /usr/sbin/mungekey -c -k "$d/munge/munge.key"
  setsid /usr/sbin/munged -F --key-file="$d/munge/munge.key" --socket="$d/munge/sock/munge.sock" \
    --pid-file="$d/munge/munged.pid" --seed-file="$d/munge/munged.seed" \
    --log-file="$d/munge/munged.log" </dev/null >"$d/munged.out" 2>&1 &
  for i in $(seq 1 50); do [ -S "$d/munge/sock/munge.sock" ] && break; sleep 0.1; done
  if ! munge -S "$d/munge/sock/munge.sock" -n </dev/null | unmunge -S "$d/munge/sock/munge.sock" >/dev/null; then
    _sci_log "munged failed"; cat "$d/munged.out" >&2; return 1
  fi

  # Waittime=0/InactiveLimit=0: never kill a task for being quiet; MinJobAge=300 keeps finished
  # tasks visible to `squeue -t all` (no accounting daemon here); ReturnToService=2 and
  # config_overrides keep the node usable whatever slurmd detects.
  cat >"$d/slurm.conf" <<EOF
ClusterName=ci
SlurmctldHost=${host}(127.0.0.1)
SlurmctldPort=${ctld_port}
SlurmdPort=${d_port}
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$d/munge/sock/munge.sock
MpiDefault=none
MailProg=/bin/true
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SwitchType=switch/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
SchedulerType=sched/backfill
SchedulerParameters=batch_sched_delay=0
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
EnforcePartLimits=ALL
StateSaveLocation=$d/state
SlurmdSpoolDir=$d/spool
SlurmctldPidFile=$d/slurmctld.pidfile
SlurmdPidFile=$d/slurmd.pidfile
SlurmctldLogFile=$d/slurmctld.log
SlurmdLogFile=$d/slurmd.log
SlurmctldDebug=info
SlurmdDebug=info
ReturnToService=2
SlurmdParameters=config_overrides
InactiveLimit=0
KillWait=5
MinJobAge=300
SlurmctldTimeout=30
SlurmdTimeout=30
Waittime=0
NodeName=${host} NodeAddr=127.0.0.1 CPUs=${ncpu} RealMemory=${mem} State=UNKNOWN
PartitionName=debug Nodes=ALL Default=YES MaxTime=INFINITE State=UP
EOF
  export SLURM_CONF="$d/slurm.conf"

  # setsid: a Ctrl-C or hang-up of the CI shell must not hit the daemons before slurm_down runs
  setsid /usr/sbin/slurmctld -D -i -f "$SLURM_CONF" </dev/null >"$d/slurmctld.out" 2>&1 &
  for i in $(seq 1 100); do scontrol ping 2>/dev/null | grep -q 'is UP' && break; sleep 0.1; done
  setsid /usr/sbin/slurmd -D -N "$host" -f "$SLURM_CONF" </dev/null >"$d/slurmd.out" 2>&1 &
  for i in $(seq 1 300); do
    if [ "$(sinfo -h -n "$host" -o %T 2>/dev/null)" = idle ]; then
      _sci_log "cluster up in $((SECONDS - t0))s on ports $ctld_port/$d_port (SLURM_CONF=$SLURM_CONF)"; return 0
    fi
    sleep 0.1
  done
  _sci_log "node did not become idle"; sinfo -R >&2 || true
  tail -n 20 "$d/slurmctld.out" "$d/slurmd.out" "$d/slurmctld.log" "$d/slurmd.log" >&2 || true
  return 1
}

# slurm_wait JOBID TIMEOUT_S: poll squeue (`sbatch --wait` can be 30 s late) until no task of JOBID
# is queued, running or completing; print "id state" per task; 0 iff every task ended COMPLETED.
slurm_wait() {
  local jid=$1 tmo=${2:-1800} t0=$SECONDS out fails=0
  while :; do
    if out=$(squeue -h -j "$jid" -r -t PD,R,CG,CF,S,RQ,RS,RH,SI,SO,ST -o %T 2>&1); then
      fails=0; [ -z "$out" ] && break
    else  # a transient failure is not "the job is gone"
      fails=$((fails + 1))
      if [ $fails -ge 20 ]; then _sci_log "squeue keeps failing: $out"; return 2; fi
    fi
    if [ $((SECONDS - t0)) -ge "$tmo" ]; then _sci_log "timeout waiting for job $jid"; scancel "$jid" || true; return 124; fi
    sleep 0.5
  done
  out=$(squeue -h -j "$jid" -r -t all -o '%i %T' 2>&1) || true
  echo "$out"
  [ -n "$out" ] && ! grep -qv ' COMPLETED$' <<<"$out"
}
