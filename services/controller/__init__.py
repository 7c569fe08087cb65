"""Controller service: object-centric costmap, FiLM-conditioned waypoint network (model.py),
training data from the simulator (data.py) and staged training (train.py), intent selection.

Public API:
    costmap.build_costmap(instances, instance_ids, distances, outlier, masks=None) -> (8, H, W) float32
    model.ModelConfig, model.WaypointNet(cfg)(costmap, intent, remaining) -> (B, 10, 4)
    model.save_checkpoint(path, model, data, metrics) / model.load_checkpoint(path) -> Checkpoint
    intents.IntentSelector: latest intent per source, the selected source, fallback to the planner
    methods.REGISTRY: "network" (weights decide IntentReact / ObjectReact), "robohop", "tango"
    logic.ControllerLogic(cfg): Guidance / Intent / IntentSelect (/ CameraFrame for TANGO) in
        -> Waypoints out (intent used, its source, fallback flag)
    train.run(train.get_config("tiny" | "full")) ; cli.train_app (`intentreact train data|run`)
"""
