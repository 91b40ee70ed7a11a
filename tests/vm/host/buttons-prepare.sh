#!/bin/bash
# tests/vm/host/buttons-prepare.sh HOSTDIR FACEBOX CACHE: the buttons scenario's camera
# footage (the four-dot layout at 640x360, 150 frames looping) into HOSTDIR (/results/host).
. "$(dirname "${BASH_SOURCE[0]}")/prepare-common.sh"
share_session buttons "$here/buttons-layout.toml" 150 loop.yuyv facebox.toml
