"""The `det` command line (DESIGN.md 12). Exit codes: 0 success, 2 bad input, 1 otherwise."""
from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from det.xla_env import set_xla_flags


def cmd_run(args) -> int:
    import dataclasses

    from det.study import StudyError, check_devices, load_study

    try:
        study = load_study(args.study)
    except StudyError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    if args.devices is not None:
        try:
            devices = check_devices(args.devices)
        except ValueError as err:
            print(f"error: --devices {args.devices}: {err}", file=sys.stderr)
            return 2
        study = dataclasses.replace(study, run=dataclasses.replace(study.run, devices=devices))
    out = Path(args.out or study.run.out_dir or Path("results") / study.study.name)
    return _sweep(args, study, out) if study.design.sweep else _run_one(args, study, out)


def _sweep(args, study, out: Path) -> int:
    """Each value of the study's design sweep as its own run under ``out`` (det.sweep), then the
    sweep's table and figure there. Every variant is checked before the first one flies."""
    from det import sweep
    from det.preflight import check_design, preflight
    from det.study import StudyError
    from fault_catalog.errors import InputError

    runs = sweep.variants(study)
    try:
        check_design(study)  # a bad value names the sweep's line
        checked = [preflight(variant) for _, variant in runs]
    except (StudyError, InputError, ValueError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    from det.engine import NominalFlightError

    (parameter, _), = study.design.sweep.items()
    folders, cannot = [], {}
    for (value, variant), named in zip(runs, checked):
        sub = out / sweep.folder(parameter, value)
        # each run's command reruns that variant alone, from its resolved study.toml
        one = argparse.Namespace(**{**vars(args), "study": str(sub / "study.toml")})
        try:
            if (code := _run_one(one, variant, sub, named, raise_nominal=True)) != 0:
                return code
            folders.append((value, sub))
        except NominalFlightError as err:  # a design answer too: this value cannot fly the mission
            print(f"{sweep.folder(parameter, value)}: {err.what}", flush=True)
            cannot[value] = err.what
    ref = sweep.reference(study)
    frame = sweep.table(parameter, folders, cannot, ref if any(v == ref for v, _ in folders) else None)
    shares = sweep.component_shares(parameter, folders)
    print(f"sweep: {sweep.write(out, frame)}, {sweep.write(out, shares, sweep.COMPONENTS_FILE)}")
    from reports.sweep import sweep_figure

    print(f"sweep figure: {sweep_figure(frame, out)}")
    print("\n".join(sweep.lines(frame) + sweep.change_lines(frame) + sweep.component_lines(shares)))
    return 0


def _run_one(args, study, out: Path, named=None, raise_nominal: bool = False) -> int:
    """One study's run into ``out``: its checks (``named``: det.preflight's result where they
    ran already), set-up, branches and report. With ``raise_nominal``, a nominal flight that
    does not fly the mission raises (det.engine.NominalFlightError) instead of exiting 2."""
    import time

    from det.preflight import preflight
    from det.results import RunFolderError, check_free
    from det.study import StudyError
    from fault_catalog.errors import InputError

    try:
        named = named or preflight(study)
    except (StudyError, InputError, ValueError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    cat = named.catalog
    try:
        check_free(out)
    except RunFolderError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    except OSError as err:
        if args.out is None and study.run.out_dir is not None:  # the study's folder: say where it is named
            print(f"error: {study.error('run.out_dir', f'cannot use {out}: {err.strerror or err}')}", file=sys.stderr)
            return 2
        return _write_error(out, err)
    print(f"{study.study.name}: trimming {study.vehicle.variant}, designing its controller and flying the "
          f"nominal {study.mission.name} mission", flush=True)
    t_setup = time.perf_counter()
    try:
        sim = _simulator(args, study, cat, named.wind)
    except ImportError as err:
        print(f"error: --backend ray needs Ray ({err}): pip install -e \".[ray]\"", file=sys.stderr)
        return 2
    except (ConnectionError, ValueError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    setup_s = time.perf_counter() - t_setup
    print(f"nominal flight: {sim.mission_time_s:.0f} s; {len(cat.modes)} fault modes (set-up {setup_s:.0f} s)", flush=True)
    try:
        work = _plan_work(study, sim, list(cat.modes))
        return _fly(args, study, sim, cat, out, setup_s, work)
    except StudyError as err:
        from det.engine import NominalFlightError  # (JAX is loaded by now: the set-up ran)

        if raise_nominal and isinstance(err, NominalFlightError):
            raise
        print(f"error: {err}", file=sys.stderr)
        return 2
    finally:
        getattr(sim, "close", lambda: None)()  # the Ray backend's actors


def _plan_work(study, sim, modes):
    """Print the planned work (det.workload) and its estimated wall time, and return it;
    StudyError above the budget."""
    from det import workload

    work = workload.planned(study, sim, modes)
    rate, source = workload.remembered_rate(study.vehicle.variant, study.run.devices)
    print(workload.estimate_line(work, rate, source), flush=True)
    workload.check_budget(study, work, rate)
    return work


def _fly(args, study, sim, cat, out: Path, setup_s: float, work) -> int:
    """The engine's run and the CLI's own files (report, command), after the set-up."""
    from det import workload
    from det.engine import run_study
    from det.results import RunFolderError
    from det.static_dynamic import write_static_dynamic
    from det.study import select_modes

    def finish(out: Path) -> None:
        write_static_dynamic(out, cat, select_modes(list(cat.modes), study.faults))
        manifest = _record_command(out, args, setup_s, work.manifest_entry())
        workload.remember_rate(manifest)
        if res := manifest.get("resolve"):
            print(f"best-first to {res['resolve_to']:.3g} per flight: {res['stopped_by']}; "
                  f"{res['unresolved_probability']:.3g} unresolved, {res['queued_probability']:.3g} of it in "
                  f"{res['queued_branches']:,} queued branches ({manifest['n_flown']:,} flown)", flush=True)
        if not args.no_report:
            from reports.build import build_report

            print(f"report: {build_report(out)}")

    try:
        run_study(study, sim, list(cat.modes), out, resume=args.resume, then=finish)
    except RunFolderError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    except OSError as err:
        return _write_error(out, err)
    print(f"results: {out}")
    return 0


def _simulator(args, study, cat, wind):
    """The study's simulator: in this process (local), or its batches shared out between Ray
    actors, each a one-device JaxSimulator (ray; raises ImportError without Ray installed,
    ConnectionError if the cluster cannot be reached)."""
    from functools import partial

    from det import runner

    from det.study import select_modes
    from det.tree import hazard_channels

    channels = hazard_channels(select_modes(list(cat.modes), study.faults))
    make = partial(runner.JaxSimulator, study.vehicle.variant, study.mission.name, dt=study.run.dt,
                   wind=wind, hazard_channels=channels)
    if args.backend == "local":
        return make(study.run.slots, study.run.devices)
    from det.ray_backend import RaySimulator

    return RaySimulator(partial(_one_device, make), study.run.slots, args.actors, args.address)


def _one_device(make, slots: int | str):
    """One Ray actor's simulator: ``slots`` pool slots on one device."""
    return make(slots, 1)


def _write_error(out: Path, err: OSError) -> int:
    """Exit 1 with a message naming the run folder (a full disk, a folder not writable)."""
    print(
        f"error: cannot write the results to {out}: {err.strerror or err}; the batches "
        "finished so far are kept there: make room and rerun with --resume",
        file=sys.stderr,
    )
    return 1


def _record_command(out: Path, args, setup_s: float, planned: dict) -> dict:
    """Add the reproduction command, the simulator's set-up time (trim, controller design,
    nominal flight, compile included; the engine's ``wall_time_s`` starts after it) and the
    planned work (det.workload) to the run's manifest.json (read by the report); returns it."""
    import json
    import shlex

    from det.results import write_json

    path = out / "manifest.json"
    manifest = json.loads(path.read_text())
    parts = ["det", "run", args.study] + (["--devices", str(args.devices)] if args.devices else [])
    if args.backend != "local":
        parts += ["--backend", args.backend] + (["--address", args.address] if args.address else [])
        parts += ["--actors", str(args.actors)] if args.actors else []
    manifest["command"] = shlex.join(parts + ["--out", str(out)])
    manifest["simulator_set_up_s"] = round(setup_s, 3)
    manifest["planned"] = planned
    write_json(path, manifest)
    return manifest


def cmd_simulate(args) -> int:
    import numpy as np
    import pyarrow as pa
    from det.results import write_parquet
    from det.runner import JaxSimulator
    from det.timeseries import unit_of
    from det.wind import parse_wind
    from sim_jax.faults import fault_set, parse_fault_spec
    from vehicles import registry
    from fault_catalog.vehicles import inventory

    try:
        spec = registry.spec(args.vehicle)
        events = [parse_fault_spec(s, inventory(registry.base(spec.name), spec.battery_packs)) for s in args.fault]
        wind = parse_wind(args.wind)
        sim = JaxSimulator(args.vehicle, args.mission, batch_size=1, devices=1, dt=args.dt, wind=wind)
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    df = sim.nominal if not events else sim.record([sim.initial_state()], [fault_set(events, 3, np.float32)])[0]
    fields = [pa.field(c, pa.string() if c == "phase" else pa.float64(), metadata={"unit": unit_of(c)})
              for c in df.columns]
    table = pa.Table.from_pandas(df, schema=pa.schema(fields), preserve_index=False)
    out = Path(args.out)
    write_parquet(out, table)
    print(f"{out}: {len(df)} samples, {df['t'].iloc[-1]:.1f} s, final phase {df['phase'].iloc[-1]}")
    if args.plots:
        for path in _write_plots(df, sim.describe(), Path(args.plots)):
            print(f"  {path}")
    return 0


def _write_plots(df, manifest: dict, folder: Path) -> list[Path]:
    """The paper's figures 16-19 of a trajectory (velocities, attitudes, rotor speeds and motor
    power with MCP/IRP, efficiency map with operating points, battery) as PNG files."""
    import base64
    import re

    from det.results import atomic_write
    from reports.figures import Figure
    from reports.mission_figures import nominal_figures

    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for fig in nominal_figures(df, manifest):
        if isinstance(fig, Figure):
            path = folder / (re.sub(r"[^a-z0-9]+", "_", fig.title.lower()).strip("_") + ".png")
            png = base64.b64decode(fig.uri.split(",", 1)[1])
            atomic_write(path, lambda tmp, png=png: tmp.write_bytes(png))
            paths.append(path)
    return paths


def cmd_vehicles(args) -> int:
    from vehicles import design, registry

    for name, s in registry.VEHICLES.items():
        print(f"{name}: {s.description}")
        print(f"  gross mass {s.gross_mass:.0f} kg, rotor radius {s.radius:.2f} m, tip speed {s.tip_speed:.0f} m/s,"
              f" {s.powertrain_summary()}, cruise {s.cruise_speed:.1f} m/s")
        print("  [vehicle.design] " + ", ".join(f"{k} = {v:.4g}" for k, v in design.values(s).items()))
    return 0


def cmd_report(args) -> int:
    from reports.cli import report_main

    return report_main(args.dir)


def cmd_sensitivity(args) -> int:
    from det import sensitivity
    from det.study import StudyError
    from fault_catalog.errors import InputError

    keys = [k.strip() for k in args.parameters.split(",") if k.strip()] if args.parameters else None
    try:
        table, classes = sensitivity.sensitivities(args.dir, keys, args.boundaries)
    except (OSError, StudyError, InputError, ValueError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    path = sensitivity.write(args.dir, table)
    print(f"{path}: {sensitivity.coverage(table) if len(table) else 'no class boundaries'} "
          f"({table.attrs['seconds']:.0f} s)")
    if len(classes):
        print(classes.to_string(index=False, float_format=lambda x: f"{x:.3g}"))
    print(f"det report {args.dir}: adds the section 'What buys safety'")
    return 0


def cmd_compare(args) -> int:
    from reports.compare import build_comparison

    try:
        print(build_comparison(args.dirs, args.out))
    except (OSError, KeyError, ValueError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    return 0


def parser() -> argparse.ArgumentParser:
    from fault_catalog.cli import add_parsers

    ap = argparse.ArgumentParser(prog="det", description="Dynamic Event Tree reliability engine for multicopters")
    sub = ap.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="run a study")
    r.add_argument("study", metavar="STUDY.toml")
    r.add_argument("--out", metavar="DIR")
    r.add_argument("--backend", choices=["local", "ray"], default="local",
                   help="ray: share the batches out between Ray actors (pip install -e \".[ray]\")")
    r.add_argument("--address", metavar="ADDR",
                   help="Ray cluster to join (auto: the one `ray start` joined; "
                        "default: a local one)")
    r.add_argument("--actors", type=int, metavar="N",
                   help="Ray actors (default: one per CPU of the cluster)")
    r.add_argument("--devices", type=int, help="host devices (cores) to fly on; default: the study's [run] devices")
    r.add_argument("--resume", action="store_true")
    r.add_argument("--no-report", action="store_true")
    r.set_defaults(func=cmd_run)
    s = sub.add_parser("simulate", help="fly one trajectory")
    s.add_argument("--vehicle", required=True)
    s.add_argument("--mission", required=True, help="ndarc | ndarc:leg2 | hover:SECONDS")
    s.add_argument("--fault", action="append", default=[], metavar="SPEC", help="COMPONENT.EFFECT@T[*MAG][+DUR]")
    s.add_argument("--wind", metavar="SPEC")
    s.add_argument("--dt", type=float, default=0.05, metavar="S")
    s.add_argument("--out", required=True, metavar="FILE.parquet")
    s.add_argument("--plots", metavar="DIR", help="also write the paper's figures 16-19 as PNG files there")
    s.set_defaults(func=cmd_simulate)
    v = sub.add_parser("vehicles", help="list the vehicles")
    v.set_defaults(func=cmd_vehicles)
    rp = sub.add_parser("report", help="(re)build DIR/report.html from a finished run")
    rp.add_argument("dir", metavar="DIR")
    rp.set_defaults(func=cmd_report)
    sn = sub.add_parser("sensitivity", help="d P(class) / d(design number) of a finished run, by differentiating "
                                            "its boundary branches' flights")
    sn.add_argument("dir", metavar="DIR")
    sn.add_argument("--parameters", metavar="A,B", help="design numbers (default: every one the vehicle has)")
    sn.add_argument("--boundaries", type=int, metavar="N",
                    help="fly only the N boundaries with the most probability between their onsets (default: all)")
    sn.set_defaults(func=cmd_sensitivity)
    cp = sub.add_parser("compare", help="put finished runs (e.g. the three architectures) side by side")
    cp.add_argument("dirs", nargs="+", metavar="DIR")
    cp.add_argument("--out", default="compare.html", metavar="FILE.html")
    cp.set_defaults(func=cmd_compare)
    add_parsers(sub)
    return ap


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    set_xla_flags()  # before JAX starts: two host devices (DESIGN.md 10), det.xla_env
    # compiled programs are cached across runs (the second `det run` of a vehicle skips ~30 s)
    os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", str(Path.home() / ".cache" / "uam-det" / "jax"))
    os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "1")
    args = parser().parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
