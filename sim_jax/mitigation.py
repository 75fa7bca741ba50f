"""What a vehicle does once a fault is detected: the guidance's mitigation codes and their names
(sim_jax.guidance flies them, det.classify reads them back from a run; free of JAX so that the
study and catalog checks load without it)."""

CONTINUE, DIVERT, LAND_NOW = 0, 1, 2
MITIGATIONS = ("continue", "divert", "land_now")  # names of the codes 0, 1, 2
