"""Derivatives of a branch's class margin, by reverse-mode automatic differentiation through its
flight (issue 29: which design change moves a class boundary, and how far).

A branch is flown from ``x0``, its state at the step its last fault becomes active, for a static
number of steps (an absorbed branch stops changing, so a longer scan changes nothing). A class
rule turns one of its final metrics into a margin

    m = sign * (metric - threshold) / scale        (> 0: the rule fires; det.classify)

and :func:`margin_gradients` returns m with dm/dp (every floating leaf of the vehicle's
parameters) and dm/dx0 (every floating leaf of the start state) of one branch, in one reverse
pass: its cost does not grow with the number of design parameters. Each step is recomputed in
the backward pass from the state before it (``jax.checkpoint``): memory holds one state per step
and one step's intermediates; compute is a few forward flights.

What the derivative is: that of the flight with every discrete decision held (a mission segment's
switch, a detection latch, a ground contact, the step at which a running maximum is reached).
It is exact between two decisions, where central finite differences with a small step agree with
it, and blind to a decision moving: a boundary set by a decision (loss of control against a
recovery) has no margin derivative that places it. det.sensitivity tells the two kinds apart.

:func:`nominal_rate` gives dx0/dt along the flight the fault interrupts (one step of it, without
the new fault), so that dm/d(onset) = dm/dx0 . dx0/dt: a later fault starts from a later state.
"""
from __future__ import annotations

from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp

from sim_jax.faults import FaultSet
from sim_jax.metrics import Metrics
from sim_jax.simulate import batched_step
from sim_jax.vehicle import VehicleConfig, VehicleParams, VehicleState, step

METRIC_INDEX = {name: i for i, name in enumerate(Metrics._fields)}


class Margin(NamedTuple):
    """A branch's class rule as arrays (with a leading branch axis where they hold several
    branches', det.sensitivity.margins_of)."""

    metric: jnp.ndarray  # int32 index into Metrics._fields (METRIC_INDEX)
    sign: jnp.ndarray  # +1 for a '>' rule, -1 for a '<' rule
    threshold: jnp.ndarray  # in the metric's unit
    scale: jnp.ndarray  # > 0, in the metric's unit: the margin is relative to it


def floating(tree) -> list[bool]:
    """Per leaf of ``tree``: is it a floating-point array (differentiable)?"""
    return [jnp.issubdtype(jnp.asarray(a).dtype, jnp.floating) for a in jax.tree.leaves(tree)]


def _split(tree):
    """(floating leaves, rebuild(floating leaves) -> tree with the other leaves as they were)."""
    leaves, tdef = jax.tree.flatten(tree)
    where = [i for i, f in enumerate(floating(tree)) if f]

    def rebuild(fl):
        out = list(leaves)
        for i, a in zip(where, fl):
            out[i] = a
        return jax.tree.unflatten(tdef, out)

    return [leaves[i] for i in where], rebuild


def margin(mt: Metrics, mg: Margin):
    """One branch's margin [-] (module docstring) from its final metrics."""
    value = jnp.stack([jnp.asarray(v, jnp.float32) for v in mt])[mg.metric]
    return mg.sign * (value - mg.threshold) / mg.scale


def _flight_margin(cfg: VehicleConfig, n_steps: int, p: VehicleParams, x0: VehicleState, f: FaultSet, mg: Margin):
    # each step recomputed in the backward pass from the state before it: compiled in 46 s for
    # the electric quadrotor (59 s with CSE prevented, the default, which a scan body does not
    # need: jax.checkpoint's documentation; 75 s as checkpointed 50-step chunks)
    body = jax.checkpoint(lambda s, _: (step(cfg, p, s, f)[0], None), prevent_cse=False)
    s, _ = jax.lax.scan(body, x0, None, length=n_steps)
    return margin(s.metrics, mg), s


@partial(jax.jit, static_argnums=(0, 1))
def margin_gradients(cfg: VehicleConfig, n_steps: int, p: VehicleParams, x0: VehicleState, f: FaultSet, mg: Margin):
    """(m, dm/dp, dm/dx0, final state) of one branch flown n_steps from x0 with
    faults f and margin mg (leaves without a branch axis). Derivatives of non-floating leaves
    are zeros. One branch per call: under vmap the program took 154 s and 3.3 GB to compile for
    the electric quadrotor, against 46 s alone, for a run of 0.3 s a batch of 16."""
    fp, rebuild_p = _split(p)
    fx, rebuild_x = _split(x0)
    value, pull, s = jax.vjp(lambda a, b: _flight_margin(cfg, n_steps, rebuild_p(a), rebuild_x(b), f, mg),
                             fp, fx, has_aux=True)
    gp, gx = pull(jnp.ones_like(value))
    return value, _zeros_else(p, gp), _zeros_else(x0, gx), s


def _zeros_else(tree, grads):
    """``tree``'s structure with ``grads`` at its floating leaves and zeros elsewhere."""
    it = iter(grads)
    leaves, tdef = jax.tree.flatten(tree)
    return jax.tree.unflatten(tdef, [next(it) if fl else jnp.zeros(jnp.shape(a), jnp.float32)
                                     for a, fl in zip(leaves, floating(tree))])


@partial(jax.jit, static_argnums=0)
def nominal_rate(cfg: VehicleConfig, p: VehicleParams, x0: VehicleState, f_before: FaultSet) -> VehicleState:
    """dx0/dt [per s] of one branch: one step of the flight without its last fault (f_before),
    differenced over dt; zeros at non-floating leaves."""
    nxt = step(cfg, p, x0, f_before)[0]
    return jax.tree.map(lambda a, b: (b - a) / cfg.dt if jnp.issubdtype(a.dtype, jnp.floating)
                        else jnp.zeros(jnp.shape(a), jnp.float32), x0, nxt)


@partial(jax.jit, static_argnums=(0, 1))
def fly_to_onset(cfg: VehicleConfig, n_steps: int, p: VehicleParams, s0: VehicleState, f: FaultSet, onset):
    """States of B branches (leaves with a leading branch axis) flown from s0 with faults f until
    the first step whose time reaches their ``onset`` (B,) [s], at most n_steps: the state whose
    step turns that fault on. Batched with the branch axis last, as the study flew them."""
    flown = batched_step(cfg)
    s0, f, onset = jax.tree.map(lambda a: jnp.moveaxis(a, 0, -1), (s0, f, onset))

    def one(s, _):
        nxt = flown(p, s, f, ())[0]
        go = s.t < onset
        return jax.tree.map(lambda a, b: jnp.where(go, b, a), s, nxt), None

    s, _ = jax.lax.scan(one, s0, None, length=n_steps)
    return jax.tree.map(lambda a: jnp.moveaxis(a, -1, 0), s)
