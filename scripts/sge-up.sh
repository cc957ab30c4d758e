#!/usr/bin/env bash
# Starts a single-node Son of Grid Engine on this machine for grain's Grid Engine tests and
# examples: sge_qmaster (with its scheduler thread) and sge_execd, in a cell of its own in a
# folder of its own (default build/sge; GRAIN_SGE_DIR to change it), this host being admin,
# submit and execution host, with a queue all.q of nproc slots and a parallel environment smp
# ($pe_slots, so -pe smp N works), and waits until the queue instance is up. The cell is made
# anew at each start (job ids start at 1 again). scripts/sge-down.sh stops exactly what this
# started. Needs root (the daemons start as root and run as sgeadmin) and Debian's
# gridengine-master, gridengine-exec and gridengine-client (the Debian package's own cell,
# /var/lib/gridengine/default, is neither used nor changed).
#
#   scripts/sge-up.sh            # prints the line to use the cluster: export SGE_ROOT=... SGE_CELL=...
#   eval "$(scripts/sge-up.sh)"  # and sets it
#
# Exit 0: the queue is up. Exit 3: Grid Engine cannot start here (the reason is on stderr and
# in $GRAIN_SGE_DIR/unavailable, which the tests read to skip with it). Exit 1: it started
# and did not come up.
set -uo pipefail
cd "$(dirname "$0")/.."
dir=$(realpath -m "${GRAIN_SGE_DIR:-build/sge}")
mkdir -p "$dir"
rm -f "$dir/unavailable"

unavailable() {
  echo "sge-up: Grid Engine cannot start here: $*" >&2
  echo "$*" >"$dir/unavailable"
  # A daemon that this run did start is stopped again.
  [ -n "${starting:-}" ] && GRAIN_SGE_DIR="$dir" scripts/sge-down.sh
  exit 3
}

[ "$(id -u)" -eq 0 ] || unavailable "not root (sge_qmaster and sge_execd start as root here; CI runs as root)"
for command in sge_qmaster sge_execd qsub qconf qstat; do
  command -v "$command" >/dev/null 2>&1 || unavailable "$command is not installed (apt-get install gridengine-master gridengine-exec gridengine-client)"
done
sgebin=/usr/lib/gridengine
for tool in spoolinit spooldefaults gethostname gethostbyaddr qconf qstat; do
  [ -x "$sgebin/$tool" ] || unavailable "$sgebin/$tool is missing (reinstall gridengine-master and gridengine-common)"
done
for part in /var/lib/gridengine/bin /var/lib/gridengine/lib /var/lib/gridengine/utilbin /usr/share/gridengine/util; do
  [ -d "$part" ] || unavailable "$part is missing (reinstall gridengine-common)"
done
# The binaries themselves: /usr/bin's wrapper costs 0.2 s a call.
qconf() { "$sgebin/qconf" "$@"; }
qstat() { "$sgebin/qstat" "$@"; }
id sgeadmin >/dev/null 2>&1 || unavailable "user sgeadmin is missing (the gridengine-common package makes it)"

# The cell: SGE_ROOT holds the package's bin, lib, utilbin and util and this cell's common/;
# the clients read act_qmaster, bootstrap and host_aliases there. Fixed ports, as the
# Debian package's (/etc/services); the line printed names them for the clients.
root="$dir/root"
cell=default
common="$root/$cell/common"
export SGE_ROOT="$root" SGE_CELL="$cell" SGE_QMASTER_PORT=6444 SGE_EXECD_PORT=6445
client="export SGE_ROOT=$SGE_ROOT SGE_CELL=$SGE_CELL SGE_QMASTER_PORT=$SGE_QMASTER_PORT SGE_EXECD_PORT=$SGE_EXECD_PORT"

# The host's name as Grid Engine resolves it (the queue instance is all.q@$host).
host=$("$sgebin/gethostname" -name 2>/dev/null)
[ -n "$host" ] || unavailable "this host's name does not resolve ($(hostname) in /etc/hosts or DNS)"

queue_up() {
  # The queue instance's line of qstat -f has 5 fields when it has no state (u: execd unheard).
  qstat -f -q "all.q@$host" 2>/dev/null | awk -v q="all.q@$host" '$1 == q && NF == 5 && $5 != "-NA-" { up = 1 } END { exit !up }'
}

# Whether pid $2 is the daemon $1 of this cell (its environment names this SGE_ROOT).
is_ours() {
  [ -n "$2" ] && [ "$(cat "/proc/$2/comm" 2>/dev/null)" = "$1" ] &&
    tr '\0' '\n' 2>/dev/null <"/proc/$2/environ" | grep -qxF "SGE_ROOT=$SGE_ROOT"
}

# The pid of the daemon $1 of this cell once it has written its pid file (in its spool
# directory $2, or a folder of it); without one in 10 s, any such daemon that runs all the
# same (so that it is stopped).
daemon_pid() {
  local file pid
  for _ in $(seq 100); do
    for file in "$2"/*.pid "$2"/*/*.pid; do
      pid=$(cat "$file" 2>/dev/null)
      is_ours "$1" "$pid" && echo "$pid" && return 0
    done
    sleep 0.1
  done
  for pid in $(pgrep -x "$1"); do is_ours "$1" "$pid" && echo "$pid"; done
  return 1
}

started_alive() {
  # Both daemons that started names are still those processes (qmaster notices a dead execd
  # only after max_unheard, 5 minutes).
  local name pid count=0
  while read -r name pid; do
    is_ours "$name" "$pid" || return 1
    count=$((count + 1))
  done <"$dir/started"
  [ "$count" -eq 2 ]
}

# Already up (an earlier sge-up.sh that sge-down.sh has not stopped): nothing to start.
if [ -f "$dir/started" ] && started_alive && queue_up; then
  echo "$client"
  exit 0
fi
# Half up (a daemon died, or it never came up): stop what is left before starting anew.
[ -f "$dir/started" ] && GRAIN_SGE_DIR="$dir" scripts/sge-down.sh
: >"$dir/started"
starting=1

# The ports must be free: qconf would otherwise reach (and configure) whichever qmaster
# holds 6444, such as the Debian package's own cell or one of another GRAIN_SGE_DIR.
for port in "$SGE_QMASTER_PORT" "$SGE_EXECD_PORT"; do
  if (exec 3<>"/dev/tcp/127.0.0.1/$port") 2>/dev/null; then
    holder=$(for name in sge_qmaster sge_execd; do for pid in $(pgrep -x "$name"); do
      echo "$name $pid ($(tr '\0' '\n' 2>/dev/null <"/proc/$pid/environ" | grep '^SGE_ROOT=' || echo "SGE_ROOT unset"))"
    done; done | tr '\n' ' ')
    unavailable "port $port is in use on 127.0.0.1 (another Grid Engine? ${holder:-no sge daemon found})"
  fi
done

# The daemons run as sgeadmin and spool in this folder: it must be reachable for that user.
su -s /bin/sh sgeadmin -c "test -x '$dir'" 2>/dev/null || unavailable "user sgeadmin cannot reach $dir (the daemons spool there as sgeadmin; choose another GRAIN_SGE_DIR)"

# Names: with 127.0.0.1 for both localhost and this host in /etc/hosts, the address resolves
# back to localhost, and qmaster refuses the clients ("client IP resolved to host name
# localhost. This is not identical to clients host name vm"); host_aliases makes them one host.
address=$(getent hosts "$host" | awk '{ print $1; exit }')
back=$([ -n "$address" ] && "$sgebin/gethostbyaddr" -name "$address" 2>/dev/null)
aliases=$host
[ -n "$back" ] && [ "$back" != "$host" ] && aliases="$host $back"

# A new cell each time: the spool (Berkeley DB), qmaster's and execd's spool directories.
rm -rf "$root" "$dir/spooldb" "$dir/qmaster" "$dir/execd"
mkdir -p "$common" "$dir/spooldb" "$dir/qmaster/job_scripts" "$dir/execd"
for part in bin lib utilbin; do ln -s "/var/lib/gridengine/$part" "$root/$part"; done
ln -s /usr/share/gridengine/util "$root/util"
cat >"$common/bootstrap" <<CONF
# Version: 6.2
# Written by scripts/sge-up.sh.
admin_user              sgeadmin
default_domain          none
ignore_fqdn             false
spooling_method         berkeleydb
spooling_lib            libspoolb
spooling_params         $dir/spooldb
binary_path             /usr/sbin
qmaster_spool_dir       $dir/qmaster
security_mode           none
listener_threads        2
worker_threads          2
scheduler_threads       1
CONF
echo "$host" >"$common/act_qmaster"
echo "$aliases" >"$common/host_aliases"
# The global configuration: the package's, with execd spooling here, root allowed to run
# jobs (min_uid 0: the tests run as root), the accounting file written at once (qacct) and
# the execd reporting every second instead of every 40 (a finished or requeued task's end
# reaches the qmaster at the execd's next report; until then a requeued task waits, "until
# clean up of a previous run has finished").
sed -e "s|^execd_spool_dir .*|execd_spool_dir        $dir/execd|" \
  -e 's|^load_report_time .*|load_report_time       00:00:01|' \
  -e 's|^min_uid .*|min_uid                0|' \
  -e 's|^min_gid .*|min_gid                0|' \
  -e 's|^reporting_params .*|reporting_params       accounting=true reporting=false flush_time=00:00:01 joblog=false sharelog=00:00:00 accounting_flush_time=00:00:00|' \
  /usr/share/gridengine/default-configuration >"$dir/global.conf"
{
  "$sgebin/spoolinit" berkeleydb libspoolb "$dir/spooldb" init &&
    "$sgebin/spooldefaults" configuration "$dir/global.conf" &&
    "$sgebin/spooldefaults" complexes /usr/share/gridengine/util/resources/centry &&
    "$sgebin/spooldefaults" usersets /usr/share/gridengine/util/resources/usersets &&
    "$sgebin/spooldefaults" managers sgeadmin
} >"$dir/init.out" 2>&1 || unavailable "the spool could not be made: $(tail -2 "$dir/init.out" | tr '\n' ' ')"
chown -R sgeadmin:sgeadmin "$root/$cell" "$dir/spooldb" "$dir/qmaster" "$dir/execd"

# sge_qmaster: forks into the background (and writes its pid in its spool directory).
sge_qmaster >"$dir/qmaster.out" 2>&1 || unavailable "sge_qmaster did not start: $(tail -2 "$dir/qmaster.out" "$dir/qmaster/messages" 2>/dev/null | tr '\n' ' ')"
pids=$(daemon_pid sge_qmaster "$dir/qmaster")
ok=$?
for pid in $pids; do echo "sge_qmaster $pid" >>"$dir/started"; done
[ "$ok" -eq 0 ] || unavailable "sge_qmaster did not come up (no pid file in 10 s): $(tail -2 "$dir/qmaster.out" "$dir/qmaster/messages" 2>/dev/null | tr '\n' ' ')"
for _ in $(seq 300); do qconf -sh >/dev/null 2>&1 && break; sleep 0.1; done
qconf -sh >/dev/null 2>&1 || unavailable "sge_qmaster does not answer: $(qconf -sh 2>&1 | tail -1; tail -2 "$dir/qmaster/messages" 2>/dev/null | tr '\n' ' ')"

# This host as admin (qmaster's host already is), submit and execution host; smp and all.q;
# the scheduler run every second and at each submit and finish, without load adjustments
# (the tests' own load must not hold jobs back; all.q has no load threshold either).
cpus=$(nproc)
cat >"$dir/exechost.conf" <<CONF
hostname              $host
load_scaling          NONE
complex_values        NONE
user_lists            NONE
xuser_lists           NONE
projects              NONE
xprojects             NONE
usage_scaling         NONE
report_variables      NONE
CONF
cat >"$dir/pe.conf" <<CONF
pe_name            smp
slots              $cpus
user_lists         NONE
xuser_lists        NONE
start_proc_args    NONE
stop_proc_args     NONE
allocation_rule    \$pe_slots
control_slaves     FALSE
job_is_first_task  TRUE
urgency_slots      min
accounting_summary FALSE
qsort_args         NONE
CONF
cat >"$dir/queue.conf" <<CONF
qname                 all.q
hostlist              $host
seq_no                0
load_thresholds       NONE
suspend_thresholds    NONE
nsuspend              1
suspend_interval      00:05:00
priority              0
min_cpu_interval      00:05:00
processors            UNDEFINED
qtype                 BATCH
ckpt_list             NONE
pe_list               smp
rerun                 FALSE
slots                 $cpus
tmpdir                /tmp
shell                 /bin/sh
prolog                NONE
epilog                NONE
shell_start_mode      posix_compliant
starter_method        NONE
suspend_method        NONE
resume_method         NONE
terminate_method      NONE
notify                00:00:60
owner_list            NONE
user_lists            NONE
xuser_lists           NONE
subordinate_list      NONE
complex_values        NONE
projects              NONE
xprojects             NONE
calendar              NONE
initial_state         default
s_rt                  INFINITY
h_rt                  INFINITY
s_cpu                 INFINITY
h_cpu                 INFINITY
s_fsize               INFINITY
h_fsize               INFINITY
s_data                INFINITY
h_data                INFINITY
s_stack               INFINITY
h_stack               INFINITY
s_core                INFINITY
h_core                INFINITY
s_rss                 INFINITY
h_rss                 INFINITY
s_vmem                INFINITY
h_vmem                INFINITY
CONF
qconf -ssconf >"$dir/sched.conf" 2>/dev/null
sed -i -e 's/^schedule_interval .*/schedule_interval                 0:0:1/' \
  -e 's/^flush_submit_sec .*/flush_submit_sec                  1/' \
  -e 's/^flush_finish_sec .*/flush_finish_sec                  1/' \
  -e 's/^job_load_adjustments .*/job_load_adjustments              NONE/' \
  -e 's/^load_adjustment_decay_time .*/load_adjustment_decay_time        0:0:0/' "$dir/sched.conf"
{
  qconf -sh | grep -qx "$host" || qconf -ah "$host"
  qconf -as "$host" &&
    qconf -Ae "$dir/exechost.conf" &&
    qconf -Ap "$dir/pe.conf" &&
    qconf -Aq "$dir/queue.conf" &&
    qconf -Msconf "$dir/sched.conf"
} >"$dir/qconf.out" 2>&1 || unavailable "the cell could not be configured: $(tail -2 "$dir/qconf.out" | tr '\n' ' ')"

# sge_execd: forks too (its spool directory for this host is $dir/execd/<name>).
sge_execd >"$dir/execd.out" 2>&1 || unavailable "sge_execd did not start: $(tail -2 "$dir/execd.out" "$dir"/execd/*/messages 2>/dev/null | tr '\n' ' ')"
pids=$(daemon_pid sge_execd "$dir/execd")
ok=$?
for pid in $pids; do echo "sge_execd $pid" >>"$dir/started"; done
[ "$ok" -eq 0 ] || unavailable "sge_execd did not come up (no pid file in 10 s): $(tail -2 "$dir/execd.out" "$dir"/execd/*/messages 2>/dev/null | tr '\n' ' ')"

for _ in $(seq 300); do
  if queue_up; then
    echo "sge-up: queue all.q@$host up ($cpus slots, pe smp) in cell $SGE_ROOT/$SGE_CELL; logs in $dir/qmaster/messages and $dir/execd" >&2
    echo "$client"
    exit 0
  fi
  sleep 0.1
done
echo "sge-up: the queue instance all.q@$host did not come up in 30 s ($(qstat -f 2>&1 | tail -1)); see $dir/qmaster/messages and $dir/execd/*/messages" >&2
exit 1
