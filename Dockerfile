# syntax=docker/dockerfile:1
# rov-thrust-allocator as a BlueOS extension (docs/blueos.md): the daemon on the host's network,
# its configuration, tuned parameters and status file in /config, which BlueOS binds to
# /usr/blueos/extensions/rov-thrust-allocator on the vehicle.
#   docker build -t rov-thrust-allocator:0.1.0 .
# Dependencies come from requirements.lock (exact versions, the ones CI tested), the package
# from a wheel built in the first stage; nothing is resolved again.

FROM python:3.11-slim AS wheel
WORKDIR /src
COPY pyproject.toml README.md ./
COPY allocator/ allocator/
COPY mavlink_bridge/ mavlink_bridge/
COPY service/ service/
COPY simulator/ simulator/
RUN pip wheel --no-cache-dir --no-deps --wheel-dir /wheels .

FROM python:3.11-slim
ENV PYTHONDONTWRITEBYTECODE=1 PYTHONUNBUFFERED=1
# The lock first: this layer is reused as long as the lock does not change.
COPY requirements.lock /tmp/requirements.lock
RUN pip install --no-cache-dir -r /tmp/requirements.lock && rm /tmp/requirements.lock
COPY --from=wheel /wheels /tmp/wheels
RUN pip install --no-cache-dir --no-deps /tmp/wheels/*.whl && rm -r /tmp/wheels

# uid 1000 is the vehicle's own user on BlueOS, so the files in the bind stay editable there.
RUN useradd --uid 1000 --user-group --no-create-home --shell /usr/sbin/nologin rovalloc \
    && install -d -o rovalloc -g rovalloc /config
# What /config gets on first start (an existing file is never overwritten).
COPY config/bluerov2.yaml config/bluerov2_heavy.yaml config/t200-performance-10-20V.csv \
     /opt/rov-thrust-allocator/config/
COPY config/daemon-blueos.yaml /opt/rov-thrust-allocator/config/daemon.yaml

# Docker creates a missing bind source owned by root, and BlueOS starts extensions as root: the
# entrypoint seeds /config, hands it to rovalloc and runs the daemon as that user (setpriv is
# util-linux's). Started as another user (docker run --user), it only seeds.
COPY --chmod=0755 <<'EOF' /usr/local/bin/rovalloc-entrypoint
#!/bin/sh
set -eu
for f in /opt/rov-thrust-allocator/config/*; do
    [ -e "/config/${f##*/}" ] || cp "$f" /config/
done
drop=""
if [ "$(id -u)" = 0 ]; then
    chown -R rovalloc:rovalloc /config
    drop="setpriv --reuid=rovalloc --regid=rovalloc --init-groups --"
fi
# The vehicle's page (docs/web.md) in its own process beside the daemon, a ground station on
# the daemon's socket; BlueOS's helper finds it on ROVALLOC_WEB_PORT and reads its
# /register_service. ROVALLOC_WEB_PORT empty: no page.
case "$*" in
    "rovalloc run "*) if [ -n "${ROVALLOC_WEB_PORT:-}" ]; then
        $drop rovalloc web --config /config/daemon.yaml --daemon udpout:127.0.0.1:14560 \
            --listen "0.0.0.0:${ROVALLOC_WEB_PORT}" --status-file /config/status.json \
            ${ROVALLOC_WEB_ARGS:-} &
    fi ;;
esac
exec $drop "$@"
EOF
ENV ROVALLOC_WEB_PORT=9170

VOLUME ["/config"]
# Healthy while the daemon rewrites its status file (every second).
HEALTHCHECK --interval=10s --timeout=3s --start-period=20s CMD ["python", "-c", "import json, sys, time; s = json.load(open('/config/status.json')); sys.exit(time.time() - s['time_unix'] > 5)"]
ENTRYPOINT ["/usr/local/bin/rovalloc-entrypoint"]
CMD ["rovalloc", "run", "--config", "/config/daemon.yaml", "--param-file", "/config/params.json", "--status-file", "/config/status.json"]

# BlueOS extension metadata (the Extensions Repository's labels). permissions is the Docker
# Engine container-create payload: MAVLink over the host's loopback (BlueOS's mavlink-router
# endpoint, docs/blueos.md) needs the host network; the bind keeps /config across updates.
LABEL version="0.1.0"
# CpuShares: ten times a default container's CPU share under contention (BlueOS's own
# container, video included, runs at the default 1024); no CapAdd, so no real-time or negative
# nice (docs/robustness.md).
LABEL permissions='{\
  "HostConfig": {\
    "NetworkMode": "host",\
    "CpuShares": 10240,\
    "Binds": ["/usr/blueos/extensions/rov-thrust-allocator:/config:rw"]\
  }\
}'
LABEL type="other"
LABEL description="Thrust allocation for six-thruster ROVs: the pilot's MANUAL_CONTROL in, thruster commands inside their bounds out, keeping the demanded direction."
LABEL authors='[\
  {"name": "rov-thrust-allocator developers", "email": ""}\
]'
LABEL company='{\
  "about": "Thrust allocation for multi-thruster underwater vehicles",\
  "name": "rov-thrust-allocator",\
  "email": ""\
}'
LABEL tags='["rov", "thrusters", "control", "mavlink"]'
LABEL requirements="core >= 1.1"
