#!/usr/bin/env bash
# On the node, from the tree root: put the parts that arrived together (docs/offline.md). Parts in the tree's bundle
# ($BUNDLE_DIR/NAME.NNN, with $BUNDLE_DIR/index/NAME.sha256) are copied to $NODE_DIR/stage, so parts may arrive a
# few at a time, this script run after each copy; once every part of NAME is there and its checksum holds, it is
# unpacked into $NODE_DIR/NAME (site, data; kernels adds to the kernel cache) and its parts are deleted. A part set
# already unpacked is skipped.
# usage: [BUNDLE_DIR=.bundle] [NODE_DIR=~/crossdex] bash tools/offline/unpack.sh
set -euo pipefail
source tools/offline/lib.sh
stage=$node/stage done_dir=$node/unpacked
mkdir -p "$stage" "$done_dir"
for m in "$bundle"/index/*.sha256; do  # what this tree brings: its part lists, and whichever parts it carries
  [ -e "$m" ] || continue
  name=$(basename "$m" .sha256)
  [ "$name" = tree ] && continue  # the tree's own checksums (record_tree), not a part list
  cmp -s "$m" "$done_dir/$name.sha256" && continue  # unpacked already
  if ! cmp -s "$m" "$stage/$name.sha256"; then rm -f "$stage/$name".[0-9][0-9][0-9]; cp "$m" "$stage/"; fi
  for p in "$bundle/$name".[0-9][0-9][0-9]; do [ -e "$p" ] && cp "$p" "$stage/"; done
done
for m in "$stage"/*.sha256; do
  [ -e "$m" ] || continue
  name=$(basename "$m" .sha256) parts=($(awk '{print $2}' "$m"))
  have=0; for p in "${parts[@]}"; do [ -e "$stage/$p" ] && have=$((have + 1)); done
  if [ $have -lt ${#parts[@]} ]; then echo "$name: $have of ${#parts[@]} parts here"; continue; fi
  (cd "$stage" && sha256sum --quiet -c "$name.sha256") || { echo "$name: a part is damaged, send it again" >&2; exit 1; }
  target=$node/$name
  [ "$name" = kernels ] || rm -rf "$target"
  mkdir -p "$target"
  (cd "$stage" && cat "${parts[@]}") | python3 -c "import sys, tarfile
tarfile.open(fileobj=sys.stdin.buffer, mode='r|xz').extractall(sys.argv[1], filter='fully_trusted')" "$target"
  (cd "$stage" && rm -f "${parts[@]}") && mv "$m" "$done_dir/"
  echo "$name: unpacked into $target ($(du -sh "$target" | cut -f1))"
done
