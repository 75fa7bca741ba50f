"""Pure-functional JAX models of multicopter vehicles.

Every model is a pair of pytrees and pure functions of them, in one argument order:
``f(params, state, inputs..., faults, t) -> state`` (or ``-> (state, outputs)``).

The one rule for what is static and what is traced:
- **Static** (Python values, hashable, part of the compiled program): anything that changes the
  *shape* or the *structure* of the computation: rotor count, drivetrain topology (which node
  a link joins), integrator choice, number of sub-steps, number of fault slots, batch size.
  These live in frozen dataclasses named ``*Config`` and are passed as ``static_argnums``.
- **Traced** (JAX arrays in ``NamedTuple`` pytrees): every number that may differ between
  branches or studies: masses, inertias, coefficients, gains, limits, fault onsets and
  magnitudes, initial states. These live in ``*Params`` and ``*State`` NamedTuples.

Arrays carry SI units; each field documents its shape and unit, e.g.
``omega: (n_rotors,) rotor speed [rad/s]``. Models are written for one branch; batched runs add
a trailing branch axis to every traced leaf with ``sim_jax.batch_last`` (struct of arrays, the
branches innermost in memory and inside the program, DESIGN.md 10), which gives ``jax.vmap``'s
results.
"""
