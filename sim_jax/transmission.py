"""Rigid drivetrain with breakable links: rotor shafts, cross-shaft segments, gearboxes.

The drivetrain is a graph of rigid inertia *nodes* (rotors, motor/gearbox nodes, the central
cross-shaft hub, engines) joined by *links* (shafts). Speeds are rotor-equivalent: a node
geared to the rotors at ratio N is stored as omega_motor / N, its inertia as J N^2 and its
torque as tau N eta. Intact links make connected groups that turn as one rigid body (the paper
section III.C: rigid components, shaft inertias only); each group accelerates at
(sum of its torques) / (sum of its inertias). A broken link splits a group, each part then
keeping its own speed. Groups come from the links on each (unique) path between two nodes, so a
break is a mask, not a change of program.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import NamedTuple

import jax.numpy as jnp
import networkx as nx

from sim_jax.faults import Component, Effect, FaultSet, active
from sim_jax.linalg import matvec


@dataclass(frozen=True)
class Link:
    """A shaft (or clutch) between two nodes; breaks on `effect` (shaft_break, or clutch_fracture
    for a clutch link) of its own slot, or on `bearing_fracture` of the bearing that carries it."""

    a: int
    b: int
    component: Component
    slot: int
    bearing_slot: int = -1  # bearing whose fracture also breaks this link (-1: none)
    effect: Effect = Effect.SHAFT_BREAK


@dataclass(frozen=True)
class DrivetrainConfig:
    """Static topology."""

    n_nodes: int
    rotor_nodes: tuple[int, ...]  # node of each rotor
    drive_nodes: tuple[int, ...]  # node each power unit (motor, engine) drives
    links: tuple[Link, ...]
    hub_gearbox_slot: int = -1  # gearbox slot every drive path crosses (central gearbox; -1: none)

    @property
    def per_rotor(self) -> bool:
        """One power unit per rotor on its own shaft, no shafting between rotors (node n + i
        drives rotor i): each rotor and its motor turn as a pair."""
        n = len(self.rotor_nodes)
        return self.drive_nodes == tuple(range(n, 2 * n)) and all(ln.component == Component.RSHAFT for ln in self.links)

    @property
    def clutch_links(self) -> bool:
        """The power units' clutches are links of the graph (they break it) rather than
        efficiencies of the drive paths."""
        return any(ln.component == Component.CLUTCH for ln in self.links)


class DrivetrainParams(NamedTuple):
    inertia: jnp.ndarray  # (n_nodes,) rotor-equivalent node inertia [kg m^2]
    gear_ratio: jnp.ndarray  # (n_drives,) power-unit speed over rotor speed [-]
    eta_drive: jnp.ndarray  # (n_drives,) efficiency power unit -> node (gears, clutch) [-]
    eta_rotor: jnp.ndarray  # (n_rotors,) efficiency node -> rotor (planetary, bearings, cross-shaft) [-]
    omega_nominal: jnp.ndarray  # () nominal rotor speed [rad/s]


def quad_cross_shafted() -> DrivetrainConfig:
    """Electric / hybrid quadrotor (paper Fig. 7-8): rotor i -- rotor shaft i -- motor-gearbox
    node i -- cross-shaft segment i -- central cross-shaft hub (node 8)."""
    links = tuple(Link(i, 4 + i, Component.RSHAFT, i, bearing_slot=i) for i in range(4)) + tuple(
        Link(4 + i, 8, Component.XSHAFT, i) for i in range(4)
    )
    return DrivetrainConfig(n_nodes=9, rotor_nodes=(0, 1, 2, 3), drive_nodes=(4, 5, 6, 7), links=links)


def quad_central_gearbox() -> DrivetrainConfig:
    """Turboshaft quadrotor (paper Fig. 9): rotor i -- rotor shaft i -- rotor gearbox node i --
    cross-shaft segment i -- central gearbox (hub, node 8, gearbox slot 5); engine k (node 9 + k)
    -- overrunning clutch k -- the central gearbox."""
    links = tuple(Link(i, 4 + i, Component.RSHAFT, i, bearing_slot=i) for i in range(4)) + tuple(
        Link(4 + i, 8, Component.XSHAFT, i) for i in range(4)
    ) + tuple(Link(9 + k, 8, Component.CLUTCH, k, effect=Effect.CLUTCH_FRACTURE) for k in range(2))
    return DrivetrainConfig(n_nodes=11, rotor_nodes=(0, 1, 2, 3), drive_nodes=(9, 10), links=links,
                            hub_gearbox_slot=4)


def independent(n: int) -> DrivetrainConfig:
    """One motor per rotor, no cross-shafting (hexa- and octocopters): rotor i -- rotor shaft i
    (carried by bearing i) -- motor (and gearbox) node n + i."""
    links = tuple(Link(i, n + i, Component.RSHAFT, i, bearing_slot=i) for i in range(n))
    return DrivetrainConfig(n_nodes=2 * n, rotor_nodes=tuple(range(n)), drive_nodes=tuple(range(n, 2 * n)),
                            links=links)


def link_intact(cfg: DrivetrainConfig, faults: FaultSet, t, acting=active) -> jnp.ndarray:
    """(n_links,) bool: the link transmits torque at time t; with ``acting`` =
    faults.detected_effect, as far as the vehicle's monitor knows."""
    out = []
    for ln in cfg.links:
        n = ln.slot + 1
        broken = acting(faults, ln.component, ln.effect, n, t)[ln.slot]
        if ln.bearing_slot >= 0:
            nb = ln.bearing_slot + 1
            broken = broken | acting(faults, Component.BEARING, Effect.BEARING_FRACTURE, nb, t)[ln.bearing_slot]
        out.append(~broken)
    return jnp.stack(out)


@lru_cache(maxsize=16)
def hung(cfg: DrivetrainConfig) -> tuple[tuple[int, ...], tuple[tuple[int, int, int], ...]]:
    """The drivetrain forest hung from a static root per tree (its lowest node): (roots,
    (parent, child, link) for every other node, each parent before its children)."""
    g = nx.Graph()
    g.add_nodes_from(range(cfg.n_nodes))
    for k, ln in enumerate(cfg.links):
        g.add_edge(ln.a, ln.b, k=k)
    if not nx.is_forest(g):
        raise ValueError(f"drivetrain {cfg} has a loop: power paths must be unique")
    roots = tuple(min(tree) for tree in nx.connected_components(g))
    edges = tuple((a, b, g.edges[a, b]["k"]) for r in roots for a, b in nx.bfs_edges(g, r))
    return roots, edges


def group_labels(cfg: DrivetrainConfig, intact) -> jnp.ndarray:
    """(n_nodes,) int32 labels, equal for nodes that turn together: across an intact link a
    node takes its parent's label, across a broken one its own index. In a forest two nodes
    share a label iff every link on the path between them holds: one select per node, where a
    product over every link for every pair of nodes (and a search for each group's lowest node)
    cost a fifth of the step at 128 slots."""
    roots, edges = hung(cfg)
    label = {r: jnp.int32(r) for r in roots}
    for parent, child, k in edges:
        label[child] = jnp.where(intact[k], label[parent], jnp.int32(child))
    return jnp.stack([label[i] for i in range(cfg.n_nodes)])


def same_group(a, b) -> jnp.ndarray:
    """(len(a), len(b)) bool: the nodes labelled a (group_labels) turn with those labelled b."""
    return a[:, None] == b[None, :]


def groups(cfg: DrivetrainConfig, intact) -> jnp.ndarray:
    """(n_nodes, n_nodes) 0/1 matrix: R[i, j] = 1 if nodes i and j turn together."""
    return group_matrix(group_labels(cfg, intact))


def group_matrix(label) -> jnp.ndarray:
    """groups() from the nodes' labels (group_labels), in the default float (float32, or
    float64 under enable_x64)."""
    return same_group(label, label).astype(jnp.result_type(float))


def node_torque(cfg: DrivetrainConfig, rotor_torque, drive_torque) -> jnp.ndarray:
    """(n_nodes,) rotor-equivalent torque on each node [N m]: rotor_torque (n_rotors,) at the
    rotor nodes, drive_torque (n_drives,) at the drive nodes (summed where they share one).
    Built from the static node lists, not by a scatter: a scatter under vmap is a loop on the
    CPU (four per step in the RK4; measured 13 % of the step at 128 slots)."""
    zero = jnp.zeros((), rotor_torque.dtype)
    at = [[] for _ in range(cfg.n_nodes)]
    for nodes, torque in ((cfg.rotor_nodes, rotor_torque), (cfg.drive_nodes, drive_torque)):
        for j, node in enumerate(nodes):
            at[node].append(torque[j])
    return jnp.stack([sum(parts[1:], parts[0]) if parts else zero for parts in at])


def node_acceleration(reach, inertia, torque):
    """(n_nodes,) rotor-equivalent acceleration [rad/s^2] of each node's rigid group. The
    torques are the branch's own, so ``reach @ torque`` is a per-branch product under vmap
    (the same bits in any batch, sim_jax/linalg.py; 19 % of the step faster than a multiply and
    sum at 128 slots); the inertias are shared, so their sum is a multiply and sum."""
    return (reach @ torque) / matvec(reach, inertia)
