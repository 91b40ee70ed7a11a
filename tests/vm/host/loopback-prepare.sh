#!/bin/bash
# tests/vm/host/loopback-prepare.sh HOSTDIR FACEBOX CACHE: the loopback scenario's session
# into HOSTDIR (/results/host): the binary's built-in 40-dot layout (config/facebox.toml) at
# 1280x720, 150 performance frames to loop, their true weights, the synth config and its
# offline calibration.
. "$(dirname "${BASH_SOURCE[0]}")/prepare-common.sh"
share_session loopback - 150 loop.yuyv truth.csv facebox.toml profile.json session.json
