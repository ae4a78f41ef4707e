# Vascular Parkour: `docker compose up` runs the service on the simulated rig.
#
# * Put PARKOUR_TOKEN=<long random string> in .env next to this file: inside the container the
#   service binds 0.0.0.0, which it refuses without a token.  The port is published on the
#   host's loopback only; change "127.0.0.1:8000:8000" to "8000:8000" to serve the lab network.
# * Runs, telemetry and video live on the named volume `parkour-data` (mounted at /data).
# * Real rig: `docker compose --profile real up parkour-real`.  It passes through the Arduino
#   coil driver (/dev/ttyACM0) and a USB camera (/dev/video0), and reads the rig config from
#   ./rig/rig.toml.  Adjust the device paths to your machine (`ls /dev/ttyACM* /dev/video*`);
#   a FLIR camera over USB3 may need `privileged: true` or its /dev/bus/usb node instead.
services:
  parkour:
    build: .
    image: vascular-parkour:latest
    restart: unless-stopped
    environment:
      PARKOUR_RIG: sim
      PARKOUR_DATA_DIR: /data
      PARKOUR_HOST: 0.0.0.0
      PARKOUR_TOKEN: ${PARKOUR_TOKEN:?set PARKOUR_TOKEN in .env}
    ports:
      - "127.0.0.1:8000:8000"
    volumes:
      - parkour-data:/data
    stop_signal: SIGTERM
    stop_grace_period: 15s

  parkour-real:
    profiles: ["real"]
    image: vascular-parkour:latest
    build: .
    restart: unless-stopped
    environment:
      PARKOUR_RIG: /config/rig.toml
      PARKOUR_DATA_DIR: /data
      PARKOUR_HOST: 0.0.0.0
      PARKOUR_TOKEN: ${PARKOUR_TOKEN:?set PARKOUR_TOKEN in .env}
    ports:
      - "127.0.0.1:8000:8000"
    volumes:
      - parkour-data:/data
      - ./rig:/config:ro
    devices:
      - /dev/ttyACM0:/dev/ttyACM0
      - /dev/video0:/dev/video0
    group_add:
      - dialout
      - video
    stop_signal: SIGTERM
    stop_grace_period: 15s

volumes:
  parkour-data:
