# The offboard host of a robot/offboard split (docs/security.md): its router, linked to the
# robot's over mutual TLS, the planner and the controller. Operators connect here (7447) with
# their own identity, e.g.
#   IR_USER=operator IR_PASSWORD_FILE=secrets/operator.password intentreact intent use operator
# Set IR_ROBOT_HOST to the robot's address (it must be in the robot certificate's names:
# `intentreact certs DIR --hosts robot.local`).
#   IR_SECRETS_DIR=$PWD/secrets IR_ROBOT_HOST=robot.local docker compose -f deploy/offboard.yml up
x-service: &service
  image: intentreact:0.1.0
  restart: unless-stopped
  depends_on: [router]
  volumes:
    - ../data:/app/data
    - ../weights:/app/weights:ro
    - ${IR_SECRETS_DIR:-./secrets}:/run/secrets:ro

services:
  router:
    <<: *service
    depends_on: []
    command: ["python", "-m", "shared.router"]
    ports: ["7447:7447"]
    environment:
      IR_LISTEN: '["tcp/0.0.0.0:7447"]'
      IR_ROUTER_CONNECT: '["tls/${IR_ROBOT_HOST:-robot}:7448"]'
      IR_ROUTER_USERS_FILE: /run/secrets/users.txt
      IR_ROUTER_LINK_PEERS: '["robot"]'
      IR_ROUTER_LOCAL_SERVICES: '["planner", "controller"]'
      IR_USER: offboard
      IR_PASSWORD_FILE: /run/secrets/offboard.password
      IR_TLS_CA: /run/secrets/ca.pem
      IR_TLS_CERT: /run/secrets/offboard.pem
      IR_TLS_KEY: /run/secrets/offboard.key
      IR_TLS_MTLS: "true"  # show this certificate to the robot's router

  planner:
    <<: *service
    command: ["python", "-m", "services.planner"]
    environment:
      IR_CONNECT: '["tcp/router:7447"]'
      IR_ROBOT_ID: robot0
      IR_USER: planner
      IR_PASSWORD_FILE: /run/secrets/planner.password
      IR_PLANNER_MAP_PATH: data/map.irmap

  controller:
    <<: *service
    command: ["python", "-m", "services.controller"]
    environment:
      IR_CONNECT: '["tcp/router:7447"]'
      IR_ROBOT_ID: robot0
      IR_USER: controller
      IR_PASSWORD_FILE: /run/secrets/controller.password
      IR_CONTROLLER_WEIGHTS: weights/v2/intentreact.pt
