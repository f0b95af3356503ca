#!/usr/bin/env bash
# Install uamflight on the companion computer: a venv in /opt/uamflight, configs in /etc/uamflight,
# the systemd unit, the udev rule for the servo adapter, the `uamflight` system user.
#
#   sudo deploy/install.sh                      install or upgrade (idempotent)
#   deploy/install.sh --prefix /tmp/root --no-venv   install the files under a root directory (tests)
#   deploy/install.sh --dry-run                 print what would be done, change nothing
#
# Configs you edited are never overwritten: a changed default is installed next to yours as *.new.
# The unit is not enabled: enabled, every boot would start (fly) a mission. Start it by hand.
set -euo pipefail

usage() { sed -n '2,11s/^# \{0,1\}//p' "$0"; }

SRC="$(cd "$(dirname "$0")/.." && pwd)"
PREFIX=""
DRY_RUN=0
VENV=1
PYTHON="${PYTHON:-python3.11}"
while [ $# -gt 0 ]; do
  case "$1" in
    --prefix) PREFIX="${2:?--prefix needs a directory}"; shift 2 ;;
    --prefix=*) PREFIX="${1#--prefix=}"; shift ;;
    --dry-run) DRY_RUN=1; shift ;;
    --no-venv) VENV=0; shift ;;
    --python) PYTHON="${2:?--python needs an interpreter}"; shift 2 ;;
    -h|--help) usage; exit 0 ;;
    *) echo "install.sh: unknown option $1" >&2; usage >&2; exit 2 ;;
  esac
done
if [ -n "$PREFIX" ]; then
  mkdir -p "$PREFIX"
  PREFIX="$(cd "$PREFIX" && pwd)"
fi
# System calls (useradd, chown, systemctl, udevadm) only for a real install as root; otherwise printed.
SYSTEM=0
if [ -z "$PREFIX" ] && [ "$DRY_RUN" -eq 0 ]; then
  if [ "$(id -u)" -ne 0 ]; then
    echo "install.sh: run as root for a system install, or give --prefix DIR (or --dry-run)" >&2
    exit 1
  fi
  SYSTEM=1
fi

OPT="$PREFIX/opt/uamflight"
ETC="$PREFIX/etc/uamflight"
UNIT_DIR="$PREFIX/etc/systemd/system"
UDEV_DIR="$PREFIX/etc/udev/rules.d"
changed=0
last_changed=0

say() { printf '%s\n' "$*"; }
run() {  # a change to the installed tree
  if [ "$DRY_RUN" -eq 1 ]; then say "would run: $*"; else "$@"; fi
}
system() {  # a change to the running system: only as root without a prefix
  if [ "$SYSTEM" -eq 1 ]; then "$@"; else say "would run: $*"; fi
}

# install_file SRC DEST MODE: ours to replace (unit, rule, docs): update when it differs.
# Sets last_changed (1 when it installed something).
install_file() {
  local src="$1" dest="$2" mode="$3"
  last_changed=0
  if [ -f "$dest" ] && cmp -s "$src" "$dest"; then
    return 0
  fi
  say "install $dest"
  run install -D -m "$mode" "$src" "$dest"
  changed=1
  last_changed=1
}

# install_config SRC DEST: the admin's to edit: install when missing, else put a changed default aside.
install_config() {
  local src="$1" dest="$2"
  if [ ! -e "$dest" ]; then
    say "install $dest"
    run install -D -m 0640 "$src" "$dest"
    changed=1
  elif ! cmp -s "$src" "$dest"; then
    if [ ! -f "$dest.new" ] || ! cmp -s "$src" "$dest.new"; then
      say "keep edited $dest; new default in $dest.new"
      run install -D -m 0640 "$src" "$dest.new"
      changed=1
    fi
  elif [ -e "$dest.new" ]; then
    say "remove stale $dest.new (the installed config is the default)"
    run rm -f "$dest.new"
    changed=1
  fi
}

# 1. The user (a system account: only on the real system, printed otherwise).
if ! getent passwd uamflight >/dev/null 2>&1; then
  system useradd --system --user-group --home-dir /var/lib/uamflight --no-create-home \
    --shell /usr/sbin/nologin --comment "uamflight flight software" uamflight
fi

# 2. The application: a venv with the drone distribution only (no extras: no matplotlib; the simulator,
# uamflight-sim in sim/, is its own distribution and never installed here: no pybullet on the drone).
if [ "$VENV" -eq 1 ]; then
  if [ ! -x "$OPT/venv/bin/python" ]; then
    say "create venv $OPT/venv"
    run "$PYTHON" -m venv "$OPT/venv"
    changed=1
  fi
  say "pip install $SRC into $OPT/venv (no-op when up to date)"
  run "$OPT/venv/bin/python" -m pip install --quiet --upgrade "$SRC"
fi
install_file "$SRC/deploy/README.md" "$OPT/share/README.md" 0644
[ -f "$SRC/deploy/PX4.md" ] && install_file "$SRC/deploy/PX4.md" "$OPT/share/PX4.md" 0644

# 3. Configs (never overwritten once edited).
for f in flight.yaml vehicle.yaml mission.yaml; do
  install_config "$SRC/config/$f" "$ETC/$f"
done
for f in vehicle.json5 ground-station.json5; do
  install_config "$SRC/deploy/zenoh/$f" "$ETC/zenoh/$f"
done
if [ "$SYSTEM" -eq 1 ]; then
  chown -R root:uamflight "$ETC"
  chmod 0750 "$ETC" "$ETC/zenoh"
fi

# 4. The unit and the udev rule.
install_file "$SRC/systemd/uamflight.service" "$UNIT_DIR/uamflight.service" 0644
if [ "$last_changed" -eq 1 ]; then
  system systemctl daemon-reload
fi
install_file "$SRC/deploy/99-uamflight-servos.rules" "$UDEV_DIR/99-uamflight-servos.rules" 0644
if [ "$last_changed" -eq 1 ]; then
  system udevadm control --reload-rules
  system udevadm trigger --subsystem-match=tty --subsystem-match=usb-serial --action=add
fi

if [ "$changed" -eq 0 ]; then
  say "up to date: nothing changed"
else
  say "done. Check the configs in $ETC, then: systemctl start uamflight (not enabled on purpose)"
fi
