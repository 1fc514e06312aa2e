#!/usr/bin/env bash
# Builds the Dockerfile's runtime stage without a registry and checks that the image
# serves as its non-root user, its SQLite database in the data directory.
#
# No base image can be pulled here, so the base (debian:bookworm-slim) is made with
# debootstrap from Debian's archive and committed with buildah; the build stage is
# replaced by the binary built on this machine (built on Debian 12, the runtime's
# release); the runtime stage is the Dockerfile's, verbatim. Needs root, buildah and
# debootstrap (`apt-get install buildah debootstrap`) and Debian's archive.
#
#   tests/image/check-runtime-stage.sh target/release/quakedrive
set -euo pipefail
binary=$(realpath "${1:?the quakedrive binary to put in the image}")
here=$(cd "$(dirname "$0")/../.." && pwd)
export STORAGE_DRIVER=vfs BUILDAH_ISOLATION=chroot
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

if ! buildah inspect localhost/debian:bookworm-slim >/dev/null 2>&1; then
  debootstrap --variant=minbase bookworm "$work/rootfs" http://deb.debian.org/debian >/dev/null
  tar -C "$work/rootfs" -cf "$work/rootfs.tar" .
  base=$(buildah from scratch)
  buildah add "$base" "$work/rootfs.tar" / >/dev/null
  buildah commit "$base" localhost/debian:bookworm-slim >/dev/null
  buildah rm "$base" >/dev/null
fi

mkdir "$work/context"
cp "$binary" "$work/context/quakedrive"
{
  printf 'FROM localhost/debian:bookworm-slim AS build\nCOPY quakedrive /src/target/release/quakedrive\n\n'
  # The runtime stage: from its FROM line to the end, its base the local one.
  awk '/^FROM debian:bookworm-slim/{f=1; print "FROM localhost/debian:bookworm-slim"; next} f' "$here/Dockerfile"
} > "$work/context/Dockerfile"
buildah bud --format docker -q -t localhost/quakedrive:runtime-check "$work/context" >/dev/null

ctr=$(buildah from localhost/quakedrive:runtime-check)
trap 'buildah rm "$ctr" >/dev/null 2>&1; rm -rf "$work"' EXIT
out=$(buildah run --user quakedrive "$ctr" -- sh -c '
  set -e
  id -un
  stat -c "%U %a" "$QUAKEDRIVE_DATA_DIR"
  QUAKEDRIVE_LISTEN=127.0.0.1:18080 quakedrive serve --allow-anonymous >/tmp/serve.log 2>&1 &
  for i in $(seq 50); do curl -fsS http://127.0.0.1:18080/healthz >/dev/null 2>&1 && break; sleep 0.2; done
  curl -fsS -o /dev/null -w "%{http_code}\n" http://127.0.0.1:18080/v1/bridges
  stat -c "%U" "$QUAKEDRIVE_DATA_DIR/quakedrive.sqlite"
  kill $! 2>/dev/null || true
')
expected=$'quakedrive\nquakedrive 750\n200\nquakedrive'
if [ "$out" != "$expected" ]; then
  printf 'the image did not serve as expected:\n%s\n' "$out" >&2
  exit 1
fi
echo "runtime stage ok: serves as quakedrive, its database in the data directory"
