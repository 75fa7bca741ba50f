"""Parquet schemas of a study run (DESIGN.md 7 and 13), with units in the field metadata.

This module is the contract between the runner, the results writer and the report.
"""
from __future__ import annotations

import pyarrow as pa


def field(name: str, typ: pa.DataType, unit: str, doc: str) -> pa.Field:
    """A column with its unit and description in the field metadata."""
    return pa.field(name, typ, metadata={"unit": unit, "doc": doc})


# Per-branch metrics kept as running minima/maxima in the simulator's carry (after the first
# fault of the branch, or over the whole flight for the nominal branch).
METRICS: tuple[tuple[str, str, str], ...] = (
    ("min_rotor_speed_ratio", "-", "lowest rotor speed over its floor (nominal; variable RPM: lowest commanded speed), rotors meant to turn"),
    ("max_rotor_speed_ratio", "-", "highest rotor speed over its floor, rotors meant to turn"),
    ("max_attitude", "rad", "largest |roll| or |pitch| excursion"),
    ("max_rate", "rad/s", "largest body angular rate magnitude"),
    ("max_altitude_loss", "m", "largest drop below the altitude at the first fault, while airborne"),
    ("max_path_deviation", "m", "largest lateral (cross-track) deviation from the planned path"),
    ("touchdown_speed", "m/s", "vertical speed at ground contact (0 if still airborne)"),
    ("touchdown_ground_speed", "m/s", "horizontal ground speed at ground contact (0 if still airborne)"),
    ("min_energy_reserve", "-", "lowest battery state of charge (or fuel fraction)"),
    ("max_motor_power_ratio", "-", "highest motor shaft power over its MCP"),
    ("time_above_irp", "s", "time any motor spent above IRP"),
    ("max_motor_temp", "K", "highest electric machine / ESC temperature"),
    ("max_battery_temp", "K", "highest battery pack temperature"),
    ("dest_distance", "m", "distance from the landing point to the planned destination"),
    ("t_end", "s", "mission time at which the branch ended"),
    ("max_envelope_excess", "m/s", "largest excess, while airborne within 20 deg of the trim attitude, of the flown speed over the flying configuration's fastest with margin, or of its distance from the nearest speed with margin inside a gap, or of its climb or descent rate over the largest with margin at that speed (vehicles.envelope; a fault met outside the new configuration's envelope starts with it)"),
)

OUTCOMES = pa.dictionary(pa.int8(), pa.string())

BRANCHES = pa.schema(
    [
        field("branch_id", pa.int64(), "-", "unique id; 0 is the nominal (no-fault) flight"),
        field("parent_id", pa.int64(), "-", "branch this one starts from (-1 for the root)"),
        field("depth", pa.int8(), "-", "number of faults on the path"),
        field("fault_path", pa.list_(pa.string()), "-", "faults on the path, `component.effect@t`"),
        field("t_branch", pa.float64(), "s", "mission time of the last fault on the path"),
        field("phase", pa.string(), "-", "mission phase at t_branch"),
        field("probability", pa.float64(), "-", "probability conditional on the parent path"),
        field("abs_probability", pa.float64(), "-", "absolute probability of the path per flight"),
        field("outcome", pa.string(), "-", "none|minor|major|critical|catastrophic|sim_error"),
        field("decided_by", pa.string(), "-", "metric and threshold that decided the class"),
        field("mitigation", pa.string(), "-", "continue|divert|land_now: guidance choice after detection"),
        field("is_leaf", pa.bool_(), "-", "true if no further branch starts from this one"),
    ]
    + [field(n, pa.float64(), u, d) for n, u, d in METRICS]
)

EVENTS = pa.schema(
    [
        field("branch_id", pa.int64(), "-", "branch in which the fault event happens"),
        field("component", pa.string(), "-", "slot name, e.g. motor1"),
        field("effect", pa.string(), "-", "effect name, e.g. no_torque"),
        field("magnitude", pa.float64(), "-", "effect magnitude"),
        field("duration", pa.float64(), "s", "effect duration (inf = permanent)"),
        field("time", pa.float64(), "s", "fault onset mission time"),
        field("mode_id", pa.string(), "-", "fault mode id of the catalog"),
        field("window_start", pa.float64(), "s", "start of the exposure window the fault stands for"),
        field("window_end", pa.float64(), "s", "end of that window (its probability covers all of it)"),
    ]
)

SUMMARY = pa.schema(
    [
        field("outcome", pa.string(), "-", "outcome class"),
        field("probability_per_flight", pa.float64(), "1/flight", "sum of leaf probabilities"),
        field("probability_per_fh", pa.float64(), "1/FH", "per flight hour (per flight / mission hours)"),
        field("target_per_fh", pa.float64(), "1/FH", "certification target of the severity band"),
        field("meets_target", pa.bool_(), "-", "probability_per_fh <= target_per_fh"),
        field("n_leaves", pa.int64(), "-", "number of leaves in this class"),
        field("top_contributors", pa.list_(pa.string()), "-", "fault modes with the largest share"),
        field("discretisation_bound", pa.float64(), "1/flight", "time-grid error bound: mass of fault windows next to one ending in another class (det.refine)"),
    ]
)

MODES = pa.schema(
    [
        field("mode_id", pa.string(), "-", "catalog fault mode (after the study's include/exclude)"),
        field("flown_mode_id", pa.string(), "-", "mode the tree flew for it: equivalent modes merged with '+'"),
        field("slot", pa.string(), "-", "component slot, e.g. motor1"),
        field("label", pa.string(), "-", "`slot.effect`"),
        field("phases", pa.list_(pa.string()), "-", "mission phases it applies to; null = all"),
        field("rate_id", pa.string(), "-", "uncertain rate it shares (the FMECA row: its slots share one)"),
        field("rate_per_h", pa.float64(), "1/FH", "catalog rate (the median of its lognormal)"),
        field("error_factor", pa.float64(), "-", "lognormal error factor, 95th / 50th percentile"),
        field("source", pa.string(), "-", "where the rate comes from"),
        field("hazard", pa.string(), "-", "hazard model: constant, arrhenius(driver, Ea, T0) or load((driver / x0)^n)"),
        field("hazard_channel", pa.int32(), "-", "column of exposure.hazard_multiplier scaling its rate; -1 = constant"),
    ]
)

EXPOSURE = pa.schema(
    [
        field("branch_id", pa.int64(), "-", "branch whose children were planned over this window"),
        field("window", pa.int32(), "-", "position in the branch's exposure, in time order"),
        field("phase", pa.string(), "-", "mission phase of the window"),
        field("t_start", pa.float64(), "s", "window start (the first one starts at the branch's last fault)"),
        field("t_end", pa.float64(), "s", "window end"),
        field("hazard_multiplier", pa.list_(pa.float64()), "-",
           "mean rate multiplier of each hazard channel over the window, from the branch's flight"),
        field("truncated", pa.bool_(), "-",
              "a window of a branch at max_depth: its further faults were not flown (truncated mass)"),
    ]
)

UNCERTAINTY = pa.schema(
    [
        field("outcome", pa.string(), "-", "outcome class, or `pruned`"),
        field("n_samples", pa.int64(), "-", "rate samples"),
        *(
            field(f"{stat}_{per}", pa.float64(), unit, f"{what} over the rate samples, {doc}")
            for per, unit, doc in (
                ("per_flight", "1/flight", "probability per flight"),
                ("per_fh", "1/FH", "per flight hour"),
            )
            for stat, what in (
                ("mean", "mean"),
                ("p05", "5th percentile"),
                ("p50", "median"),
                ("p95", "95th percentile"),
            )
        ),
        field("target_per_fh", pa.float64(), "1/FH", "certification target of the severity band"),
        field("probability_meets_target", pa.float64(), "-", "fraction of samples with per_fh <= target"),
    ]
)

RATE_IMPORTANCE = pa.schema(
    [
        field("rate_id", pa.string(), "-", "uncertain rate (FMECA row)"),
        field("labels", pa.list_(pa.string()), "-", "`slot.effect` of the modes sharing it"),
        field("rate_per_h", pa.float64(), "1/FH", "median rate of one of its modes (per slot)"),
        field("error_factor", pa.float64(), "-", "lognormal error factor"),
        field("importance", pa.float64(), "-", "corr(ln P_catastrophic, ln rate)^2: variance share of ln P explained"),
        field("rank", pa.int64(), "-", "1 = most important"),
    ]
)


# ---- sampled parameters (hybrid DET, det.hdet); only in runs with [uncertainty.parameters]

SAMPLE_FIELD = field("sample", pa.int32(), "-", "parameter sample the branch is flown with (samples.parquet)")


def _quantity(name: str, suffix: str = "", what: str = "sampled value") -> pa.Field:
    from det.parameters import QUANTITIES  # the quantities and their units

    unit, _, doc = QUANTITIES[name]
    return field(name + suffix, pa.float64(), unit, f"{what}: {doc}")


def samples_schema(names: list[str]) -> pa.Schema:
    """samples.parquet: one row per parameter sample."""
    return pa.schema(
        [
            field("sample", pa.int64(), "-", "sample index (branches.parquet `sample`)"),
            field("weight", pa.float64(), "-", "its weight in every class probability, 1/N"),
            *(_quantity(n) for n in names),
            *(
                field(f"p_{c}", pa.float64(), "1/flight", f"probability of class {c} per flight given this sample")
                for c in ("none", "minor", "major", "critical", "catastrophic", "sim_error", "pruned")
            ),
        ]
    )


PARAMETER_UNCERTAINTY = pa.schema(
    [
        field("outcome", pa.string(), "-", "outcome class"),
        field("n_samples", pa.int64(), "-", "parameter samples N"),
        *(
            field(f"{stat}_per_flight", pa.float64(), "1/flight", f"{what} of the class probability over the samples")
            for stat, what in (
                ("mean", "mean (= summary.parquet)"),
                ("sd", "standard deviation"),
                ("stderr", "standard error of the mean, sd / sqrt(N) (iid estimate; a Latin hypercube does no worse)"),
                ("min", "smallest"),
                ("p05", "5th percentile"),
                ("p50", "median"),
                ("p95", "95th percentile"),
                ("max", "largest"),
            )
        ),
        field("mean_per_fh", pa.float64(), "1/FH", "mean per flight hour"),
        field("target_per_fh", pa.float64(), "1/FH", "certification target of the severity band"),
        field("fraction_meeting_target", pa.float64(), "-", "fraction of samples whose per-FH probability meets the target"),
    ]
)


def flips_schema(names: list[str]) -> pa.Schema:
    """sample_flips.parquet: one row per (fault path, class) of paths whose class depends on the sample."""
    return pa.schema(
        [
            field("fault_path", pa.list_(pa.string()), "-", "faults on the path, `component.effect@t` (same in every sample)"),
            field("depth", pa.int8(), "-", "number of faults on the path"),
            field("outcome", pa.string(), "-", "class the path ends in for these samples"),
            field("n_samples", pa.int64(), "-", "samples in which it ends in this class"),
            field("samples", pa.list_(pa.int64()), "-", "those samples"),
            field("abs_probability", pa.float64(), "-", "their weighted path probability per flight"),
            *(f for n in names for f in (_quantity(n, "_min", "lowest sampled value in this class"),
                                         _quantity(n, "_max", "highest sampled value in this class"))),
        ]
    )
