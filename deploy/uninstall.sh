#!/usr/bin/env bash
# Remove uamflight: the unit, the udev rule, /opt/uamflight. Configs (/etc/uamflight), logs
# (/var/log/uamflight), state (/var/lib/uamflight) and the user stay unless --purge.
#
#   sudo deploy/uninstall.sh [--purge]
#   deploy/uninstall.sh --prefix DIR [--purge]     remove from a root directory (tests)
#   deploy/uninstall.sh --dry-run                  print what would be done
set -euo pipefail

usage() { sed -n '2,8s/^# \{0,1\}//p' "$0"; }

PREFIX=""
DRY_RUN=0
PURGE=0
while [ $# -gt 0 ]; do
  case "$1" in
    --prefix) PREFIX="${2:?--prefix needs a directory}"; shift 2 ;;
    --prefix=*) PREFIX="${1#--prefix=}"; shift ;;
    --dry-run) DRY_RUN=1; shift ;;
    --purge) PURGE=1; shift ;;
    -h|--help) usage; exit 0 ;;
    *) echo "uninstall.sh: unknown option $1" >&2; usage >&2; exit 2 ;;
  esac
done
SYSTEM=0
if [ -z "$PREFIX" ] && [ "$DRY_RUN" -eq 0 ]; then
  if [ "$(id -u)" -ne 0 ]; then
    echo "uninstall.sh: run as root, or give --prefix DIR (or --dry-run)" >&2
    exit 1
  fi
  SYSTEM=1
fi

say() { printf '%s\n' "$*"; }
run() { if [ "$DRY_RUN" -eq 1 ]; then say "would run: $*"; else "$@"; fi; }
system() { if [ "$SYSTEM" -eq 1 ]; then "$@"; else say "would run: $*"; fi; }

if [ "$SYSTEM" -eq 1 ] && systemctl is-active --quiet uamflight; then
  # Stopping it in the air lands the vehicle; that must be the operator's decision, not a side effect.
  echo "uninstall.sh: uamflight is running; stop it first (systemctl stop uamflight)" >&2
  exit 1
fi

remove() {
  local p
  for p in "$@"; do
    if [ -e "$p" ] || [ -L "$p" ]; then
      say "remove $p"
      run rm -rf -- "$p"
    fi
  done
}

system systemctl disable uamflight.service
remove "$PREFIX/etc/systemd/system/uamflight.service"
system systemctl daemon-reload
remove "$PREFIX/etc/udev/rules.d/99-uamflight-servos.rules"
system udevadm control --reload-rules
remove "$PREFIX/opt/uamflight"
if [ "$PURGE" -eq 1 ]; then
  remove "$PREFIX/etc/uamflight" "$PREFIX/var/log/uamflight" "$PREFIX/var/lib/uamflight"
  if getent passwd uamflight >/dev/null 2>&1; then
    system userdel uamflight
  fi
else
  say "kept configs $PREFIX/etc/uamflight, logs $PREFIX/var/log/uamflight (--purge removes them)"
fi
