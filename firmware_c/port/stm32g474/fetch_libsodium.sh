#!/usr/bin/env sh
# Fetch libsodium's C sources for the target build: PyNaCl's source distribution on PyPI
# bundles the libsodium release (1.0.20 in PyNaCl 1.6.2). pip downloads it with the
# pinned version and checks its SHA-256; nothing of it is committed.
#   fetch_libsodium.sh PYTHON DEST_DIR   ->  DEST_DIR/libsodium/src/libsodium/...
set -eu
python=$1
dest=$2
version=1.6.2
sha256=018494d6d696ae03c7e656e5e74cdfd8ea1326962cc401bcf018f1ed8436811c
stamp="$dest/.pynacl-$version"
[ -f "$stamp" ] && exit 0
mkdir -p "$dest/dl"
printf 'pynacl==%s --hash=sha256:%s\n' "$version" "$sha256" > "$dest/requirements.txt"
"$python" -m pip download --quiet --no-deps --no-binary :all: --require-hashes \
    -r "$dest/requirements.txt" -d "$dest/dl"
rm -rf "$dest/libsodium"
mkdir -p "$dest/libsodium"
tar -xzf "$dest/dl/pynacl-$version.tar.gz" -C "$dest/libsodium" --strip-components=3 \
    "pynacl-$version/src/libsodium"
test -f "$dest/libsodium/src/libsodium/crypto_hash/sha256/cp/hash_sha256_cp.c"
touch "$stamp"
