#!/usr/bin/env bash
# Install crawld as systemd services on the robot host (docs/deploy.md).
#
#   deploy/install.sh [--prefix P] [--destdir D] [--no-venv] [--no-user] [--python PY]
#                     [--pip-args "ARGS"] [--robots R,R,... [--robot R]
#                     [--operators "NAME=R,R NAME=*"] [--viewers "NAME ..."]] [--ros2]
#                     [--bridge naoqi|lola|sim|mujoco] [--uninstall]
#
# --bridge: the robot's bridge (default naoqi; lola on a NAO V6 driven through LoLA, sim or
# mujoco for a robot-less rehearsal): crawld.service pulls in crawld-bridge@KIND.service and is
# ordered after it, so a stop lays the robot down before that bridge ramps its stiffness off.
# Only one bridge may drive a robot: the NAOqi bridge must not run beside the LoLA one.
#
# --ros2: also the ROS 2 gateway, crawld-ros2.service (`crawld ros2`, docs/ros2.md), with its
# own zenoh user "ros2" (P/etc/crawld/zenoh/ros2.json5, password in ros2-secrets.env).
#
# --robots: a lab router: credentials and access control per robot (crawld acl, docs/deploy.md);
# P/etc/crawld/zenoh/ then holds daemon-R, bridge-R and one json5 per operator and viewer
# (default operator: "operator=*"), and lab-secrets.env (their passwords, kept across runs),
# instead of the one-robot daemon/bridge/operator json5. --robot R: the robot of this host (one
# of --robots; alone, a lab of that one robot): crawld.service and crawld-bridge@ run it as
# daemon-R and bridge-R. Default: this host's name if it is one of --robots, else the first.
#
# Lays out (P = --prefix, default empty, i.e. /):
#   P/opt/crawld/venv              Python venv with crawld[naoqi] (skipped with --no-venv)
#   P/opt/crawld/bin/crawld-router the zenoh router of crawld-router.service
#   P/opt/crawld/share/doc/        deploy.md
#   P/opt/crawld/MANIFEST          sha256 of every installed file (what --uninstall removes)
#   P/etc/crawld/crawld.toml       daemon and bridge config
#   P/etc/crawld/zenoh/            router/daemon/bridge/operator json5, users.txt, secrets.env
#   P/etc/systemd/system/          crawld.service, crawld-bridge@.service, crawld-router.service
# Paths inside the installed files name P; DESTDIR (or --destdir) only stages them elsewhere
# (packaging). Idempotent: files are written only when their content differs, so a second run
# changes nothing. Config files an admin edited are kept (the new version goes beside as .new).
set -euo pipefail

SRC=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
PREFIX=""
DESTDIR=${DESTDIR:-}
WITH_VENV=1
WITH_USER=1
PYTHON=python3
PIP_ARGS=""
UNINSTALL=0
SERVICE_USER=crawld
ROBOTS=""
ROBOT=""
OPERATORS="operator=*"
VIEWERS=""
WITH_ROS2=0
BRIDGE=naoqi

usage() { sed -n '2,7p' "$0" | sed 's/^# \{0,1\}//'; }
die() { echo "install.sh: $*" >&2; exit 1; }
say() { echo "install.sh: $*"; }

while [[ $# -gt 0 ]]; do
    case $1 in
        --prefix) PREFIX=${2:?--prefix needs a directory}; shift 2 ;;
        --prefix=*) PREFIX=${1#*=}; shift ;;
        --destdir) DESTDIR=${2:?--destdir needs a directory}; shift 2 ;;
        --destdir=*) DESTDIR=${1#*=}; shift ;;
        --no-venv) WITH_VENV=0; shift ;;
        --no-user) WITH_USER=0; shift ;;
        --python) PYTHON=${2:?--python needs an interpreter}; shift 2 ;;
        --pip-args) PIP_ARGS=${2?--pip-args needs a value}; shift 2 ;;
        --robots) ROBOTS=${2:?--robots needs R,R,...}; shift 2 ;;
        --robot) ROBOT=${2:?--robot needs a robot name}; shift 2 ;;
        --operators) OPERATORS=${2?--operators needs "NAME=R,R ..."}; shift 2 ;;
        --viewers) VIEWERS=${2?--viewers needs "NAME ..."}; shift 2 ;;
        --ros2) WITH_ROS2=1; shift ;;
        --bridge) BRIDGE=${2:?--bridge needs naoqi, lola, sim or mujoco}; shift 2 ;;
        --bridge=*) BRIDGE=${1#*=}; shift ;;
        --uninstall) UNINSTALL=1; shift ;;
        -h|--help) usage; exit 0 ;;
        *) usage >&2; die "unknown option $1" ;;
    esac
done
PREFIX=${PREFIX%/}
DESTDIR=${DESTDIR%/}
[[ -z $PREFIX || $PREFIX == /* ]] || die "--prefix $PREFIX: must be an absolute path"
[[ -z $DESTDIR || $DESTDIR == /* ]] || die "DESTDIR $DESTDIR: must be an absolute path"
[[ $BRIDGE =~ ^(naoqi|lola|sim|mujoco)$ ]] \
    || die "--bridge $BRIDGE: allowed: naoqi, lola, sim, mujoco"
[[ -n $ROBOTS || -z $ROBOT ]] || ROBOTS=$ROBOT  # --robot alone: a lab of that one robot
if [[ -n $ROBOTS ]]; then
    if [[ -z $ROBOT ]]; then
        ROBOT=${ROBOTS%%,*}
        host=$(hostname -s 2>/dev/null || true)
        [[ ,$ROBOTS, == *,"$host",* ]] && ROBOT=$host
    fi
    [[ ,$ROBOTS, == *,"$ROBOT",* ]] || die "--robot $ROBOT: allowed: one of --robots $ROBOTS"
fi
# a lab runs crawld acl: with --no-venv, on --python, which must have crawld's dependencies
if [[ -n $ROBOTS && $WITH_VENV == 0 && $UNINSTALL == 0 ]]; then
    (cd "$SRC" && "$PYTHON" -c 'import crawld.tools.acl' 2> /dev/null) \
        || die "--robots: crawld acl needs a Python with crawld's dependencies; $PYTHON has not" \
               "(with --no-venv, name one: --python /path/to/venv/bin/python)"
fi

ROOT="$DESTDIR$PREFIX"          # where files are written
OPT="$PREFIX/opt/crawld"        # the paths the installed files name
ETC="$PREFIX/etc/crawld"
UNITDIR="$PREFIX/etc/systemd/system"
MANIFEST="$DESTDIR$OPT/MANIFEST"
UNITS=(crawld.service crawld-bridge@.service crawld-router.service)
HOST=0      # not staging into a DESTDIR: the service user and file groups are real
[[ -z $DESTDIR ]] && HOST=1
SYSTEMD=0   # units land in the running system's /etc/systemd/system: systemctl applies
[[ $HOST == 1 && -z $PREFIX && -d /run/systemd/system ]] && SYSTEMD=1

sha() { sha256sum "$1" | cut -d' ' -f1; }
rel() { echo "${1#"$ROOT"/}"; }

# ---------------------------------------------------------------- uninstall
if [[ $UNINSTALL == 1 ]]; then
    [[ -f $MANIFEST ]] || { say "nothing installed under ${ROOT:-/} (no $MANIFEST)"; exit 0; }
    if [[ $SYSTEMD == 1 ]]; then
        systemctl disable --now crawld.service crawld-router.service || true
        systemctl disable --now crawld-ros2.service 2> /dev/null || true
        systemctl stop 'crawld-bridge@*.service' || true
    fi
    while read -r sum path; do
        f="$ROOT/$path"
        [[ -e $f ]] || continue
        if [[ $(sha "$f") == "$sum" ]]; then
            rm -f "$f"
        else
            say "kept $f (changed since install)"
        fi
    done < "$MANIFEST"
    rm -rf "$DESTDIR$OPT/venv"
    rm -f "$MANIFEST"
    for d in "$DESTDIR$OPT/share/doc" "$DESTDIR$OPT/share" "$DESTDIR$OPT/bin" "$DESTDIR$OPT" \
             "$DESTDIR$ETC/zenoh" "$DESTDIR$ETC"; do
        [[ -d $d ]] && rmdir --ignore-fail-on-non-empty "$d"
    done
    [[ $SYSTEMD == 1 ]] && systemctl daemon-reload
    say "uninstalled from ${ROOT:-/} (user $SERVICE_USER and /var/lib/crawld are left in place)"
    exit 0
fi

# ---------------------------------------------------------------- install
STAGE=$(mktemp -d)
trap 'rm -rf "$STAGE"' EXIT
CHANGED=()
declare -A OLD_SUM=()
if [[ -f $MANIFEST ]]; then
    while read -r sum path; do OLD_SUM[$path]=$sum; done < "$MANIFEST"
fi
: > "$STAGE/MANIFEST"

# put SRC DEST MODE [config]: write DEST only if missing or different. A config file that was
# edited since we installed it is kept; ours goes beside it as DEST.new.
put() {
    local src=$1 dest=$2 mode=$3 kind=${4:-file} r
    r=$(rel "$dest")
    mkdir -p "$(dirname "$dest")"
    if [[ -e $dest ]] && cmp -s "$src" "$dest"; then
        if [[ $(stat -c %a "$dest") != "$mode" ]]; then chmod "$mode" "$dest"; CHANGED+=("$r"); fi
    elif [[ -e $dest && $kind == config && $(sha "$dest") != "${OLD_SUM[$r]:-}" ]]; then
        put "$src" "$dest.new" "$mode"
        say "kept $dest (edited locally); the shipped version is $dest.new"
    else
        install -m "$mode" "$src" "$dest"
        CHANGED+=("$r")
    fi
    echo "$(sha "$src") $r" >> "$STAGE/MANIFEST"
}

# Paths in the shipped files name /opt/crawld and /etc/crawld; a prefix install renames them.
relocate() {
    if [[ -n $PREFIX ]]; then
        sed -e "s#/opt/crawld#$OPT#g" -e "s#/etc/crawld#$ETC#g" "$1"
    else
        cat "$1"
    fi
}

if [[ $WITH_USER == 1 && $HOST == 1 ]] && ! getent passwd "$SERVICE_USER" > /dev/null; then
    useradd --system --user-group --home-dir /var/lib/crawld --no-create-home \
        --shell /usr/sbin/nologin "$SERVICE_USER"
    say "created system user $SERVICE_USER"
    CHANGED+=("user $SERVICE_USER")
fi

# Zenoh passwords: generated once, kept across runs (so the second run renders the same files).
SECRETS="$DESTDIR$ETC/zenoh/secrets.env"
if [[ ! -f $SECRETS ]]; then
    mkdir -p "$(dirname "$SECRETS")"
    umask 077
    {
        echo "# zenoh usrpwd passwords of this crawld install (generated by install.sh)"
        for who in OPERATOR DAEMON BRIDGE; do
            echo "${who}_PASSWORD=$(head -c 24 /dev/urandom | base64 | tr -d '+/=')"
        done
    } > "$SECRETS"
    umask 022
    CHANGED+=("$(rel "$SECRETS")")
fi
# shellcheck disable=SC1090
source "$SECRETS"
echo "$(sha "$SECRETS") $(rel "$SECRETS")" >> "$STAGE/MANIFEST"

if [[ $WITH_VENV == 1 ]]; then
    VENV="$DESTDIR$OPT/venv"
    if [[ ! -x $VENV/bin/python ]]; then
        "$PYTHON" -m venv "$VENV"
        CHANGED+=("$(rel "$VENV")")
    fi
    # Reinstall only when the source changed.
    src_sum=$(cd "$SRC" && find pyproject.toml crawld bridges -type f \
        ! -path '*/__pycache__/*' ! -name '*.pyc' -print0 | sort -z | xargs -0 sha256sum | sha256sum | cut -d' ' -f1)
    if [[ $(cat "$VENV/.crawld-source" 2>/dev/null) != "$src_sum" ]]; then
        # shellcheck disable=SC2086
        "$VENV/bin/python" -m pip install --quiet $PIP_ARGS "$SRC[naoqi]"
        echo "$src_sum" > "$VENV/.crawld-source"
        CHANGED+=("$(rel "$VENV") (crawld from $SRC)")
    fi
    # The kernels compiled ahead of time (crawld.core.aot; a no-op when current): the daemon
    # then maps no numba/LLVM (docs/benchmarks.md "Issue 30"). It needs gcc and Python's
    # headers; without them the daemon runs numba's JIT (≈ 220 MB resident rather than ≈ 75).
    if aot=$("$VENV/bin/python" -m crawld.core.aot 2>&1); then
        if [[ $aot == *"built: "* ]]; then CHANGED+=("$(rel "$VENV") (kernels compiled)"); fi
    else
        echo "warning: kernels not compiled ahead of time (numba's JIT instead): ${aot##*$'\n'}" >&2
    fi
fi

render_zenoh() {
    relocate "$1" | sed -e "s#@OPERATOR_PASSWORD@#$OPERATOR_PASSWORD#g" \
        -e "s#@DAEMON_PASSWORD@#$DAEMON_PASSWORD#g" -e "s#@BRIDGE_PASSWORD@#$BRIDGE_PASSWORD#g"
}
for f in router daemon bridge operator; do
    render_zenoh "$SRC/config/zenoh/$f.json5" > "$STAGE/$f.json5"
done
printf 'operator:%s\ndaemon:%s\nbridge:%s\n' \
    "$OPERATOR_PASSWORD" "$DAEMON_PASSWORD" "$BRIDGE_PASSWORD" > "$STAGE/users.txt"
relocate "$SRC/deploy/crawld.toml" > "$STAGE/crawld.toml"
sed -e "1s#.*#\#!$OPT/venv/bin/python#" "$SRC/deploy/crawld-router" > "$STAGE/crawld-router"
for u in "${UNITS[@]}"; do relocate "$SRC/deploy/systemd/$u" > "$STAGE/$u"; done
# the daemon's bridge: the unit it pulls in and is ordered after (the daemon's --bridge names
# the kind of robot: mujoco's is a simulated one, as sim's)
if [[ $BRIDGE != naoqi ]]; then
    sed -i -e "s#crawld-bridge@naoqi\.service#crawld-bridge@$BRIDGE.service#g" \
        -e "s#^\(ExecStart=.* run --bridge \)naoqi #\1${BRIDGE/mujoco/sim} #" "$STAGE/crawld.service"
    grep -q "run --bridge ${BRIDGE/mujoco/sim} " "$STAGE/crawld.service" \
        && ! grep -q "crawld-bridge@naoqi" "$STAGE/crawld.service" \
        || die "the shipped crawld.service is not what --bridge rewrites"
fi
# A lab: the router's ACL and users per robot (crawld acl, with the crawld just installed, or
# this Python with --no-venv) replace the one-robot router.json5 and users.txt.
LAB_FILES=()
if [[ -n $ROBOTS ]]; then
    ACL_PY=$PYTHON
    [[ $WITH_VENV == 1 ]] && ACL_PY="$DESTDIR$OPT/venv/bin/python"
    LAB_SECRETS="$DESTDIR$ETC/zenoh/lab-secrets.env"
    acl_args=(--robots "$ROBOTS" --out "$STAGE/lab" --users-file "$ETC/zenoh/users.txt"
              --passwords "$LAB_SECRETS")
    for o in $OPERATORS; do acl_args+=(--operator "$o"); done
    for v in $VIEWERS; do acl_args+=(--viewer "$v"); done
    [[ -f $LAB_SECRETS ]] || CHANGED+=("$(rel "$LAB_SECRETS")")
    (cd "$SRC" && "$ACL_PY" -m crawld acl "${acl_args[@]}" > /dev/null) \
        || die "crawld acl failed (robots $ROBOTS, operators $OPERATORS, viewers $VIEWERS)"
    echo "$(sha "$LAB_SECRETS") $(rel "$LAB_SECRETS")" >> "$STAGE/MANIFEST"
    # the lab's, in their usual place; the one-robot daemon/bridge/operator json5 name users
    # that the lab's users.txt does not have: not installed (an earlier install's go below)
    rm -f "$STAGE/daemon.json5" "$STAGE/bridge.json5" "$STAGE/operator.json5"
    for f in router.json5 operator.json5 users.txt; do
        [[ -f $STAGE/lab/$f ]] && mv "$STAGE/lab/$f" "$STAGE/$f"
    done
    for f in "$STAGE"/lab/*.json5; do LAB_FILES+=("$(basename "$f")"); done
    # this host's robot: its daemon and bridge run with its own credentials, as generated
    daemon_id="--robot $ROBOT --set zenoh.config_file=$ETC/zenoh/daemon-$ROBOT.json5"
    bridge_id="--robot $ROBOT --set zenoh.config_file=$ETC/zenoh/bridge-$ROBOT.json5"
    sed -i -e "s#^\(ExecStart=.* run --bridge [a-z]* --config $ETC/crawld.toml\)\$#\1 $daemon_id#" \
        "$STAGE/crawld.service"
    sed -i -e "s#--set zenoh.config_file=$ETC/zenoh/bridge.json5\$#$bridge_id#" \
        -e "s#(user \"bridge\")#(user \"bridge-$ROBOT\")#" "$STAGE/crawld-bridge@.service"
    sed -i -e "s#$ETC/zenoh/daemon.json5#$ETC/zenoh/daemon-$ROBOT.json5#" "$STAGE/crawld.toml"
    grep -q "daemon-$ROBOT.json5" "$STAGE/crawld.service" \
        && grep -q "bridge-$ROBOT.json5" "$STAGE/crawld-bridge@.service" \
        || die "the shipped units' ExecStart= lines are not what --robots rewrites"
fi

# ---- --ros2: the ROS 2 gateway (docs/ros2.md), its unit and its own zenoh user ----------
if [[ $WITH_ROS2 == 1 ]]; then
    ROS2_SECRETS="$DESTDIR$ETC/zenoh/ros2-secrets.env"
    if [[ ! -f $ROS2_SECRETS ]]; then
        mkdir -p "$(dirname "$ROS2_SECRETS")"
        (umask 077; echo "ROS2_PASSWORD=$(head -c 24 /dev/urandom | base64 | tr -d '+/=')" \
            > "$ROS2_SECRETS")
        CHANGED+=("$(rel "$ROS2_SECRETS")")
    fi
    # shellcheck disable=SC1090
    source "$ROS2_SECRETS"
    echo "$(sha "$ROS2_SECRETS") $(rel "$ROS2_SECRETS")" >> "$STAGE/MANIFEST"
    echo "ros2:$ROS2_PASSWORD" >> "$STAGE/users.txt"
    relocate "$SRC/config/zenoh/ros2.json5" | sed -e "s#@ROS2_PASSWORD@#$ROS2_PASSWORD#g" \
        > "$STAGE/ros2.json5"
    relocate "$SRC/deploy/systemd/crawld-ros2.service" > "$STAGE/crawld-ros2.service"
    put "$STAGE/ros2.json5" "$DESTDIR$ETC/zenoh/ros2.json5" 640 config
    put "$STAGE/crawld-ros2.service" "$DESTDIR$UNITDIR/crawld-ros2.service" 644
    put "$SRC/docs/ros2.md" "$DESTDIR$OPT/share/doc/ros2.md" 644
    SERVICE_FILES_ROS2=(ros2.json5)
fi

put "$STAGE/crawld.toml" "$DESTDIR$ETC/crawld.toml" 644 config
put "$STAGE/router.json5" "$DESTDIR$ETC/zenoh/router.json5" 644 config
for f in daemon bridge; do
    [[ -f $STAGE/$f.json5 ]] && put "$STAGE/$f.json5" "$DESTDIR$ETC/zenoh/$f.json5" 640 config
done
[[ -f $STAGE/operator.json5 ]] \
    && put "$STAGE/operator.json5" "$DESTDIR$ETC/zenoh/operator.json5" 600 config
put "$STAGE/users.txt" "$DESTDIR$ETC/zenoh/users.txt" 640
put "$STAGE/crawld-router" "$DESTDIR$OPT/bin/crawld-router" 755
put "$SRC/docs/deploy.md" "$DESTDIR$OPT/share/doc/deploy.md" 644
for u in "${UNITS[@]}"; do put "$STAGE/$u" "$DESTDIR$UNITDIR/$u" 644; done
SERVICE_FILES=(users.txt)
[[ -z $ROBOTS ]] && SERVICE_FILES+=(daemon.json5 bridge.json5)
SERVICE_FILES+=(${SERVICE_FILES_ROS2[@]+"${SERVICE_FILES_ROS2[@]}"})
for f in "${LAB_FILES[@]}"; do  # the robots' own credentials for the service user, the rest 0600
    case $f in
        daemon-*|bridge-*) put "$STAGE/lab/$f" "$DESTDIR$ETC/zenoh/$f" 640; SERVICE_FILES+=("$f") ;;
        *) put "$STAGE/lab/$f" "$DESTDIR$ETC/zenoh/$f" 600 ;;
    esac
done

# The service user reads the credentials it needs; nobody else does.
if [[ $HOST == 1 ]] && getent group "$SERVICE_USER" > /dev/null; then
    for f in "${SERVICE_FILES[@]}"; do
        p="$ROOT/etc/crawld/zenoh/$f"
        [[ $(stat -c %G "$p") == "$SERVICE_USER" ]] || { chgrp "$SERVICE_USER" "$p"; CHANGED+=("$p group"); }
    done
fi


# Files an earlier install wrote that this one does not (a one-robot install turned lab, a
# robot dropped from --robots): removed if unchanged since, else kept and named. Passwords
# are kept (a lab install run once without --robots must not lose the lab's).
declare -A NEW=()
while read -r _ path; do NEW[$path]=1; done < "$STAGE/MANIFEST"
for path in "${!OLD_SUM[@]}"; do
    f="$ROOT/$path"
    [[ -n ${NEW[$path]:-} || ! -e $f || $path == *secrets.env ]] && continue
    if [[ $(sha "$f") == "${OLD_SUM[$path]}" ]]; then
        rm -f "$f"
        CHANGED+=("$path (removed: no longer installed)")
    else
        say "kept $f (edited locally; no longer installed)"
    fi
done

sort -k2 "$STAGE/MANIFEST" > "$STAGE/MANIFEST.sorted"
if ! cmp -s "$STAGE/MANIFEST.sorted" "$MANIFEST"; then
    install -D -m 644 "$STAGE/MANIFEST.sorted" "$MANIFEST"
fi

if [[ ${#CHANGED[@]} -eq 0 ]]; then
    say "up to date under ${ROOT:-/}: nothing changed"
    exit 0
fi
printf 'install.sh: changed %s\n' "${CHANGED[@]}"
if [[ $SYSTEMD == 1 ]]; then
    systemctl daemon-reload
    say "enable with: systemctl enable --now crawld-router.service crawld.service crawld-bridge@$BRIDGE.service"
    [[ $WITH_ROS2 == 1 ]] && say "and the ROS 2 gateway: systemctl enable --now crawld-ros2.service"
fi
