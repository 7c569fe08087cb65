# The robot host of a robot/offboard split (docs/security.md): its router, the camera or the
# simulator, perception and safety. The offboard host (deploy/offboard.yml) links its router
# to this one over mutual TLS on port 7448; every process authenticates (users.txt) and the
# router's access control lets only safety publish safety/cmd and only operators publish
# intents, goals, teleop and resets. Secrets come from IR_SECRETS_DIR on the host (made by
# `intentreact credentials DIR` and `intentreact certs DIR`), mounted read-only, never built in.
#   IR_SECRETS_DIR=$PWD/secrets docker compose -f deploy/robot.yml --profile sim up
# `intentreact up --compose deploy/robot.yml --no-router` runs the same services locally.
x-service: &service
  image: intentreact:0.1.0
  restart: unless-stopped
  depends_on: [router]
  ipc: host
  volumes:
    - ../data:/app/data
    - ${IR_SECRETS_DIR:-./secrets}:/run/secrets:ro

services:
  router:
    <<: *service
    depends_on: []
    command: ["python", "-m", "shared.router"]
    ports: ["7448:7448"]  # the link from the offboard router; 7447 stays on this host
    environment:
      IR_LISTEN: '["tcp/0.0.0.0:7447", "tls/0.0.0.0:7448"]'
      IR_ROUTER_USERS_FILE: /run/secrets/users.txt
      IR_ROUTER_LINK_PEERS: '["offboard"]'
      IR_ROUTER_LOCAL_SERVICES: '["sim", "camera", "perception", "safety"]'
      IR_TLS_CA: /run/secrets/ca.pem
      IR_TLS_CERT: /run/secrets/robot.pem
      IR_TLS_KEY: /run/secrets/robot.key
      IR_TLS_MTLS: "true"

  perception:
    <<: *service
    command: ["python", "-m", "services.perception"]
    environment:
      IR_CONNECT: '["tcp/router:7447"]'
      IR_ROBOT_ID: robot0
      IR_USER: perception
      IR_PASSWORD_FILE: /run/secrets/perception.password
      IR_PERCEPTION_MAP_PATH: data/map.irmap

  safety:
    <<: *service
    command: ["python", "-m", "services.safety"]
    environment:
      IR_CONNECT: '["tcp/router:7447"]'
      IR_ROBOT_ID: robot0
      IR_USER: safety
      IR_PASSWORD_FILE: /run/secrets/safety.password

  sim:
    <<: *service
    profiles: ["sim"]
    command: ["python", "-m", "services.sim"]
    environment:
      IR_CONNECT: '["tcp/router:7447"]'
      IR_ROBOT_ID: robot0
      IR_USER: sim
      IR_PASSWORD_FILE: /run/secrets/sim.password
      IR_SIM_MODE: realtime

  camera:
    <<: *service
    profiles: ["camera"]
    command: ["python", "-m", "services.camera"]
    devices: ["/dev/video0:/dev/video0"]
    environment:
      IR_CONNECT: '["tcp/router:7447"]'
      IR_ROBOT_ID: robot0
      IR_USER: camera
      IR_PASSWORD_FILE: /run/secrets/camera.password
