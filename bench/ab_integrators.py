"""Variants for bench/kernel_ab.py: the mechanical plant integrated by RK4 (as flown), RK3, RK2
and Euler (bench/README.md, eighth pass: what the plant's integration costs)."""
from sim_jax import plant, vehicle

RK4 = plant.rk4


def _add(x, k, h):
    return type(x)(*(_add(a, b, h) if isinstance(a, tuple) else a + h * b for a, b in zip(x, k)))


def _rk3(cfg, p, m, u, dt):
    f = lambda x: plant.plant_derivative(cfg, p, x, u)
    k1 = f(m)
    k2 = f(_add(m, k1, 0.5 * dt))
    k3 = f(_add(_add(m, k1, -dt), k2, 2.0 * dt))
    return _add(m, _add(_add(k1, k2, 4.0), k3, 1.0), dt / 6.0)


def _rk2(cfg, p, m, u, dt):
    f = lambda x: plant.plant_derivative(cfg, p, x, u)
    k1 = f(m)
    return _add(m, _add(k1, f(_add(m, k1, dt)), 1.0), dt / 2.0)


def _euler(cfg, p, m, u, dt):
    return _add(m, plant.plant_derivative(cfg, p, m, u), dt)


def _use(integrator):
    return lambda: setattr(vehicle, "rk4", integrator)


VARIANTS = {"rk4": _use(RK4), "rk3": _use(_rk3), "rk2": _use(_rk2), "euler": _use(_euler)}
