"""Simulator: MuJoCo procedural apartments, RGB-D + instance camera, unicycle base,
geodesic expert, benchmark episodes, metrics, and the `sim` service.

Public API (import from the named module):

    services.sim.scene:     STRUCTURE_IDS, Scene, SceneObject, Geom, Door, Room, Box2,
                            generate_scene(seed: int, version: int = 1) -> Scene;
                            scene.structure_ids, .categories, .instances, .version, .template
    services.sim.mjcf:      scene_to_mjcf(scene, SimConfig) -> str
    services.sim.sim_config: SimConfig(width=320, height=240, hfov_deg=120, camera_height=0.4,
                            map_camera_height=1.3, robot_radius=0.18, step_dt=0.1, ...)
                            .intrinsics -> (fx, fy, cx, cy)
    services.sim.world:     Simulator(scene, cfg=None); .reset(pose) -> pose;
                            .step(v, w, dt=None) -> StepResult(pose, collided, displacement);
                            .render(pose=None, camera_height=None) -> Observation(rgb, depth,
                            instances, pose, intrinsics, camera_height); .pose; .close()
    services.sim.occupancy: occupancy_grid(scene, resolution=0.05, robot_top=0.35) -> Grid
                            (occupied bool (rows=y, cols=x), origin, resolution, to_cell, to_world)
    services.sim.geodesic:  Geodesic(scene, resolution=0.05, robot_radius=0.18, goal_radius=1.0)
                            .distance(a_xy, b_xy), .distance_field(goal_xy) -> (rows, cols),
                            .distance_to_object(xy, object_id), .object_distance_field(id),
                            .path(a_xy, b_xy) -> (N, 2), .path_to_object(a_xy, id) -> (N, 2),
                            .free (inflated free mask on .occupancy's grid); path_length(xy)
    services.sim.expert:    goal_field(geo, object_id), expert_labels(geo, field, pose) -> (10, 4)
                            robot-frame waypoints down the goal's geodesic field (the training
                            labels; the evaluation's `bound`)
    services.sim.episodes:  TASKS, Episode, make_episodes(seed, task, n, geodesic=None)
                            -> list[Episode]; raises EpisodeError saying why
    services.sim.traversal: Traversal, render_traversal(sim, route), save_traversal(path, t),
                            load_traversal(path) -> Traversal; TraversalError
    evaluation.metrics:   success_rate, spl, soft_spl, mean_steps_of_successes, summarize
    services.sim.view:      draw_scene(scene, episodes, path) -> Path; draw_layout(ax, scene)
    services.sim.cli:       typer `app`: view --seed N [--version 2] -o PNG, sheet --version 2
                            --seeds A-B -o PNG (contact sheet), teach, reset
    services.sim.logic:     SimLogic (service logic; modes lockstep / realtime / replay)

Instance ids (version 1, the default): 0 nothing, 1 floor, 2 wall, 3 ceiling, 4 door frame,
objects >= 10. Version 2 (docs/scenes.md): only 0, 1, 3 are structure; every wall segment, door
leaf, frame side and window is its own instance >= 10.
Importing services.sim.render (done by world) picks MUJOCO_GL: egl, else osmesa.
"""
