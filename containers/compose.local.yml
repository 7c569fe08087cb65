# The images scripts/containers.sh builds without a registry, over docker-compose.yml:
#   scripts/containers.sh up   (docker-compose -f docker-compose.yml -f containers/compose.local.yml)
# perception, planner, safety and camera need the runtime base alone (no torch, no MuJoCo).
services:
  router:
    image: localhost/intentreact-router:1.10.2
  perception:
    image: localhost/intentreact-runtime:0.1.0
  planner:
    image: localhost/intentreact-runtime:0.1.0
  controller:
    image: localhost/intentreact-controller:0.1.0
  safety:
    image: localhost/intentreact-runtime:0.1.0
  sim:
    image: localhost/intentreact-sim:0.1.0
  colocated:
    image: localhost/intentreact-controller:0.1.0
  viz:
    image: localhost/intentreact-viz:0.1.0
  camera:
    image: localhost/intentreact-runtime:0.1.0
