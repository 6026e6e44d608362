#!/usr/bin/env bash
# Makes the keys of robots on other hosts (README "Robots on other hosts").
#
#   scripts/make-remote-keys.sh DIR ID [ID ...]
#
# writes DIR/mothership.keys (every ID's `ID:password` line: the mothership's --remote-keys) and
# DIR/ID.key for each ID (its own line only: that worker's `sim-worker run --keys`). Passwords are
# 24 random bytes from /dev/urandom, base64. Existing files are not overwritten. These are test and
# field keys alike: keep DIR private (it is made mode 700, the files 600).
set -euo pipefail
if [[ $# -lt 2 ]]; then
    echo "usage: $0 DIR ID [ID ...]" >&2
    exit 2
fi
dir=$1
shift
mkdir -p "$dir"
chmod 700 "$dir"
umask 077
all="$dir/mothership.keys"
if [[ -e "$all" ]]; then
    echo "$all exists; not overwritten (remove it, or pick another DIR)" >&2
    exit 1
fi
for id in "$@"; do
    if [[ ! "$id" =~ ^[A-Za-z0-9_.-]{1,32}$ ]]; then
        echo "worker id $id: use 1 to 32 characters of [A-Za-z0-9_.-]" >&2
        exit 2
    fi
done
for id in "$@"; do
    pw=$(head -c 24 /dev/urandom | base64 | tr -d '\n')
    echo "$id:$pw" >>"$all"
    echo "$id:$pw" >"$dir/$id.key"
done
echo "wrote $all and $# worker keys to $dir"
