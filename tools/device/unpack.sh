#!/usr/bin/env bash
# Sourced by session.sh and launch.sh on a GPU machine: unpack the wheel parts that this call carries
# (.devwheels/x*) or that earlier calls copied to ~/stage into ~/site, and a kernel cache from an earlier session
# (.devkernels parts, ~/wcstage) into ~/warpcache. Needs elapsed() from the sourcing script.
mkdir -p $HOME/stage
for p in .devwheels/x*/part.*; do [ -e "$p" ] && cp "$p" $HOME/stage/; done  # a part carried in this call
if ls $HOME/stage/part.* > /dev/null 2>&1; then
  mkdir -p $HOME/site
  cat $HOME/stage/part.* | python3 -c "import sys, tarfile; tarfile.open(fileobj=sys.stdin.buffer, mode='r|xz')\
.extractall(sys.argv[1], filter='fully_trusted')" $HOME/site && rm -f $HOME/stage/part.*
  echo "site unpacked: $(elapsed) s"
fi
export WARP_CACHE_PATH=$HOME/warpcache  # the teachers' cache (run.sh without TAG): its kernels are the bench's
for p in .devkernels/part.*; do [ -e "$p" ] && mkdir -p $HOME/wcstage && cp "$p" $HOME/wcstage/; done
if ls $HOME/wcstage/part.* > /dev/null 2>&1; then  # kernels compiled in an earlier session (same warp, sm_90)
  cat $HOME/wcstage/part.* | tar xJ -C $HOME && rm -rf $HOME/wcstage
  echo "kernel cache unpacked: $(du -sh $WARP_CACHE_PATH | cut -f1), $(elapsed) s"
fi
