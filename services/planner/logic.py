"""Planner logic: PerceptionObjects -> Guidance + planner and goal intents. Pure (no Zenoh).

Inputs: perception/objects (latest), goal (fifo). One Dijkstra per (map, goal), cached.
A missing / corrupt map or a goal not in the map is logged with the file or goal named, kept
in stats, and answered with safe guidance (intent_valid False, every distance the outlier)
until a good Goal arrives: the service never goes down on it."""

from __future__ import annotations

import logging
import math
import time
from collections import OrderedDict
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from services.planner.config import PlannerConfig
from services.planner.guidance import frame_guidance, goal_direction, max_finite
from shared import keys
from shared.geometry import unit
from shared.mapfile import load_map
from shared.messages import Goal, Guidance, Intent, Message, PerceptionObjects
from shared.service import Logic
from shared.topomap import MapError, TopoMap
from shared.topoplan import Plan, adjacency, plan_to_object

log = logging.getLogger("intentreact.planner")


NO_MAP = (
    "no map and goal: build a map (intentreact map build TRAVERSAL.npz -o map.irmap), then set "
    "IR_PLANNER_MAP_PATH and IR_PLANNER_GOAL_OBJECT or send a Goal with map_path"
)


class PlannerLogic(Logic):
    outputs = {keys.GUIDANCE: Guidance, keys.intent("planner"): Intent, keys.intent("goal"): Intent}

    def __init__(self, cfg: PlannerConfig) -> None:
        self.cfg = cfg
        self.inputs = {keys.OBJECTS: (PerceptionObjects, "latest"), keys.GOAL: (Goal, "fifo")}
        self.bias = math.radians(cfg.intent_bias_deg)
        self.topo: TopoMap | None = None
        self.adj: sp.csr_array | None = None
        self.map_key: tuple[str, float] | None = None  # (path, mtime) of the loaded map
        self.goal_object: int = cfg.goal_object if cfg.goal_object is not None else -1
        self.plan: Plan | None = None
        self.plans: OrderedDict[tuple[tuple[str, float], int], Plan] = OrderedDict()
        self.last_error = ""
        self.dijkstra_ms = 0.0
        if cfg.map_path:
            self.set_goal(self.goal_object, cfg.map_path)

    # -- map and goal ---------------------------------------------------------------------
    def _fail(self, error: MapError) -> None:
        self.plan, self.last_error = None, str(error)
        log.error("service=planner error=%s (answering with safe guidance)", error)

    def set_goal(self, goal_object: int, map_path: str | None = None) -> bool:
        """Switch map and/or goal. Returns False (and logs) when unusable."""
        self.goal_object = int(goal_object)
        path = map_path or (self.map_key[0] if self.map_key else None)
        if path is None:
            self._fail(
                MapError(
                    f"goal object {goal_object}: no map loaded; send a Goal with map_path or set IR_PLANNER_MAP_PATH"
                )
            )
            return False
        try:
            stamp = (str(path), Path(path).stat().st_mtime)
        except OSError:
            stamp = (str(path), -1.0)
        if stamp != self.map_key:  # new path, or the file changed on disk: hot reload
            self.topo, self.adj, self.map_key = None, None, None
            try:
                self.topo = load_map(path)
            except MapError as e:
                self._fail(e)
                return False
            self.adj = adjacency(
                self.topo.num_nodes, self.topo.edge_src, self.topo.edge_dst, self.topo.edge_weight
            )
            self.map_key = stamp
            log.info(
                "service=planner map=%s nodes=%d edges=%d",
                path,
                self.topo.num_nodes,
                self.topo.edge_src.size,
            )
        if self.goal_object < 0:
            self._fail(MapError(f"no goal object set for map {path}; send a Goal message"))
            return False
        cache_key = (self.map_key, self.goal_object)
        plan = self.plans.get(cache_key)
        if plan is None:
            assert self.topo is not None
            t0 = time.perf_counter()
            try:
                plan = plan_to_object(self.topo, self.goal_object, self.adj)
            except MapError as e:
                self._fail(e)
                return False
            self.dijkstra_ms = (time.perf_counter() - t0) * 1e3
            self.plans[cache_key] = plan
            while len(self.plans) > self.cfg.plan_cache_size:
                self.plans.popitem(last=False)
        self.plans.move_to_end(cache_key)
        self.plan, self.last_error = plan, ""
        log.info(
            "service=planner goal=%d reachable_nodes=%d",
            self.goal_object,
            int(np.isfinite(plan.distance).sum()),
        )
        return True

    # -- per frame ------------------------------------------------------------------------
    def handle(self, key: str, msg: Message, now: float) -> list[tuple[str, Message]]:
        if key == keys.GOAL:
            assert isinstance(msg, Goal)
            self.set_goal(msg.object_id, msg.map_path)
            return []
        assert isinstance(msg, PerceptionObjects)
        return self.guide(msg)

    def _safe(self, obj: PerceptionObjects) -> Guidance:
        return Guidance(
            **obj.header(),
            instances=obj.instances,
            instance_ids=obj.instance_ids,
            distances=[self.cfg.outlier] * len(obj.instance_ids),
            outlier=self.cfg.outlier,
            intent_valid=False,
            subgoal_from="none",
            goal_object=self.goal_object,
            pose=obj.pose,
            plan_error=self.last_error or NO_MAP,
        )

    def guide(self, obj: PerceptionObjects) -> list[tuple[str, Message]]:
        if self.plan is None or self.topo is None:
            return [(keys.GUIDANCE, self._safe(obj))]
        n = self.topo.num_nodes
        matched = [
            [m for m in nodes if 0 <= m < n] for nodes in obj.matched_nodes
        ]  # map mismatch guard
        g = frame_guidance(
            self.topo,
            self.plan,
            matched,
            obj.localized_images,
            obj.pose,
            self.cfg.outlier,
            self.bias,
            self.cfg.localized_widen,
            target=self.cfg.intent_target,
            lookahead=self.cfg.route_lookahead_m,
        )
        guidance = Guidance(
            **obj.header(),
            instances=obj.instances,
            instance_ids=obj.instance_ids,
            distances=g.distances,
            outlier=self.cfg.outlier,
            max_distance=max_finite(self.plan.distance),
            subgoal_node=g.subgoal_node,
            next_node=g.next_node,
            intent=unit(g.angle),
            intent_valid=g.intent_valid,
            subgoal_from=g.subgoal_from,
            remaining=g.remaining,
            goal_object=self.goal_object,
            pose=obj.pose,
            heading_known=obj.heading_known,
        )
        out: list[tuple[str, Message]] = [(keys.GUIDANCE, guidance)]
        ttl = self.cfg.intent_ttl_s
        if g.intent_valid:
            out.append(
                (
                    keys.intent("planner"),
                    Intent(
                        **obj.header(),
                        source="planner",
                        angle=g.angle,
                        ttl_s=ttl,
                        vector=unit(g.angle),
                    ),
                )
            )
        phi_goal = goal_direction(self.topo, self.plan, obj.pose)
        out.append(
            (
                keys.intent("goal"),
                Intent(
                    **obj.header(), source="goal", angle=phi_goal, ttl_s=ttl, vector=unit(phi_goal)
                ),
            )
        )
        return out

    def stats_extra(self) -> dict:
        return {
            "map": self.map_key[0] if self.map_key else "",
            "nodes": self.topo.num_nodes if self.topo else 0,
            "goal": self.goal_object,
            "plan": self.plan is not None,
            "reachable_nodes": int(np.isfinite(self.plan.distance).sum()) if self.plan else 0,
            "dijkstra_ms": round(self.dijkstra_ms, 3),
            "error": self.last_error,
        }
