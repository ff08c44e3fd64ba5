#!/usr/bin/env bash
# Sourced by the scripts of tools/offline (docs/offline.md): where things live, the part format, the tree's commit.
#   NODE_DIR    the node's working folder (default ~/crossdex): stage/ (parts as they arrive), site/ (the Python
#               packages), data/ (assets, reference data, built objects, nets, start states), kernels/ (the warp
#               kernel cache), trees/ (a copy of the tree per start), jobs/, runs/, results/, logs/, ckpt-in/
#   BUNDLE_DIR  the bundle, relative to the tree root (default .bundle): parts NAME.000, NAME.001, ... and index/
node=${NODE_DIR:-$HOME/crossdex}
bundle=${BUNDLE_DIR:-.bundle}

pack_stream() {  # NAME SRC DEST SIZE [tar options]: SRC's contents as one xz-compressed tar cut into DEST/NAME.000,
  # NAME.001, ... of SIZE (split -b: 30M, 1G, ...) each, their checksums in DEST/index/NAME.sha256
  local name=$1 src=$2 dest=$3 size=$4; shift 4
  mkdir -p "$dest/index" && rm -f "$dest/$name".[0-9][0-9][0-9] "$dest/index/$name.sha256"
  tar -C "$src" "$@" -cf - . | xz -6 -T0 | split -b "$size" -d -a 3 - "$dest/$name."
  (cd "$dest" && sha256sum "$name".[0-9][0-9][0-9]) > "$dest/index/$name.sha256.new"
  mv "$dest/index/$name.sha256.new" "$dest/index/$name.sha256"
}

record_tree() {  # in a git checkout: the commit (with -dirty when tracked files changed) and a checksum of every
  # tracked file as it is now, into $bundle/index/commit and tree.sha256
  mkdir -p "$bundle/index"
  local dirty=; [ -n "$(git status --porcelain --untracked-files=no)" ] && dirty=-dirty
  echo "$(git rev-parse HEAD)$dirty" > "$bundle/index/commit"
  git ls-files -z | while IFS= read -r -d '' f; do [ -f "$f" ] && printf '%s\0' "$f"; done | xargs -0 -r sha256sum \
    > "$bundle/index/tree.sha256"
}

tree_commit() {  # the commit of the tree in the current folder: git's in a checkout; else the one recorded for it
  # (record_tree), with -modified when a tracked file differs from the record; none without a record
  if [ "$(git rev-parse --show-toplevel 2>/dev/null)" = "$PWD" ]; then
    local dirty=; [ -n "$(git status --porcelain --untracked-files=no)" ] && dirty=-dirty
    echo "$(git rev-parse HEAD)$dirty"
  elif [ ! -s "$bundle/index/commit" ]; then
    echo none
  elif sha256sum --quiet --status -c "$bundle/index/tree.sha256" 2>/dev/null; then
    cat "$bundle/index/commit"
  else
    echo "$(cat "$bundle/index/commit")-modified"
  fi
}
