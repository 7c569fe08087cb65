# IntentReact on one robot: a Zenoh router plus one container per service (client mode).
# `intentreact up` reads this file too (services, commands, environment), so local runs and
# deployments cannot drift. All configuration is environment only.
x-service: &service
  image: intentreact:0.1.0
  build: .
  restart: unless-stopped
  depends_on: [router]
  ipc: host  # same-host Zenoh shared memory for camera frames
  volumes: ["./data:/app/data"]

services:
  router:
    image: eclipse/zenoh:1.10.2
    command: ["--no-multicast-scouting", "-l", "tcp/0.0.0.0:7447"]
    ports: ["7447:7447"]
    restart: unless-stopped

  perception:
    <<: *service
    command: ["python", "-m", "services.perception"]
    environment:
      IR_CONNECT: '["tcp/router:7447"]'
      IR_ROBOT_ID: robot0
      IR_PERCEPTION_MAP_PATH: data/map.irmap

  planner:
    <<: *service
    command: ["python", "-m", "services.planner"]
    environment:
      IR_CONNECT: '["tcp/router:7447"]'
      IR_ROBOT_ID: robot0
      IR_PLANNER_MAP_PATH: data/map.irmap

  controller:
    <<: *service
    command: ["python", "-m", "services.controller"]
    environment:
      IR_CONNECT: '["tcp/router:7447"]'
      IR_ROBOT_ID: robot0
      IR_CONTROLLER_WEIGHTS: weights/v2/intentreact.pt

  safety:
    <<: *service
    command: ["python", "-m", "services.safety"]
    environment:
      IR_CONNECT: '["tcp/router:7447"]'
      IR_ROBOT_ID: robot0

  sim:
    <<: *service
    profiles: ["sim"]
    command: ["python", "-m", "services.sim"]
    environment:
      IR_CONNECT: '["tcp/router:7447"]'
      IR_ROBOT_ID: robot0
      IR_SIM_MODE: realtime

  # Perception, planner, controller and safety in one process: messages between them are
  # handed over in memory instead of crossing the router (docs/performance.md). Instead of the
  # four above: docker compose --profile sim --profile colocated up router sim colocated
  # `intentreact up --colocate perception,planner,controller,safety` runs the same placement.
  colocated:
    <<: *service
    profiles: ["colocated"]
    command: ["python", "-m", "services.colocate", "perception", "planner", "controller", "safety"]
    environment:
      IR_CONNECT: '["tcp/router:7447"]'
      IR_ROBOT_ID: robot0
      IR_PERCEPTION_MAP_PATH: data/map.irmap
      IR_PLANNER_MAP_PATH: data/map.irmap
      IR_CONTROLLER_WEIGHTS: weights/v2/intentreact.pt

  # Foxglove viewer (docs/viz.md): `docker compose --profile viz up viz`, then open
  # ws://localhost:8765 in Foxglove. It listens on all interfaces inside the container;
  # the port is published on the host's loopback only (the server has no authentication).
  viz:
    <<: *service
    profiles: ["viz"]
    command: ["python", "-m", "services.viz"]
    ports: ["127.0.0.1:8765:8765"]
    environment:
      IR_CONNECT: '["tcp/router:7447"]'
      IR_ROBOT_ID: robot0
      IR_VIZ_HOST: 0.0.0.0
      IR_VIZ_MAP_PATH: data/map.irmap

  camera:  # the real robot's camera instead of the simulator: --profile camera
    <<: *service
    profiles: ["camera"]
    command: ["python", "-m", "services.camera"]
    devices: ["/dev/video0:/dev/video0"]
    environment:
      IR_CONNECT: '["tcp/router:7447"]'
      IR_ROBOT_ID: robot0
      IR_CAMERA_SOURCE: "0"
      IR_CAMERA_DEPTH_PATH: ""
