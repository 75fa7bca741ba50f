"""The report's sections, each a function of the run data returning (anchor, heading, HTML)."""

from __future__ import annotations

import html
import json

from reports import analysis
from reports.contributor_figures import fault_time_map, pareto_figure
from reports.envelope import envelope_figure
from reports.mission_figures import nominal_figures
from reports.run_folder import RunData
from reports import single_failures as sf
from reports.static_dynamic import beta_html, fta_html, hazards_html
from reports.tables import (
    contributors_table,
    grid_bound_table,
    headline_table,
    html_table,
    mass_table,
    num,
    paths_table,
    severity_scheme_table,
)
from reports.template import figure_html
from reports.transients import transient_figures
from reports.tree_plot import tree_figure
from reports.tree_view import explorer_html
from reports.parameters import parameter_samples
from reports.sensitivity import what_buys_safety
from reports.uncertainty import rate_data

Section = tuple[str, str, str]
RESIDUAL_TOL = 1e-6  # leaves + errored + pruned must sum to one within this (DET engine issue)
SUMMARY_TOL = 1e-9  # relative: summary.parquet per-class sums vs the leaves they come from


def headline(run: RunData) -> Section:
    mass = analysis.mass_accounting(run)
    warn = ""
    if abs(mass["residual"]) > RESIDUAL_TOL:
        warn = (
            f'<p class="warn">Probability mass does not add up: residual {mass["residual"]:.3e} '
            f"(tolerance {RESIDUAL_TOL:g}). The numbers below are incomplete.</p>"
        )
    if not run.manifest.get("complete", True):
        warn += '<p class="warn">The run is not complete (manifest: complete = false).</p>'
    rows = analysis.headline(run)
    for h in rows:
        if abs(h.per_flight - h.leaf_sum) > SUMMARY_TOL * max(h.per_flight, 1e-300):
            warn += (
                f'<p class="warn">summary.parquet says {h.per_flight:.6e} per flight '
                f"for {h.outcome}, its leaves in branches.parquet sum to {h.leaf_sum:.6e}.</p>"
            )
    intro = (
        f"<p>Mission time {run.mission_hours * 60:.1f} min ({run.mission_hours:.4f} flight hours); "
        "per flight hour = per flight / mission hours. PASS/FAIL compares the per-flight-hour "
        "probability with the target of the severity band; the bound adds all unresolved mass (pruned "
        "below the cutoff, truncated at the depth limit) and errored mass to the class.</p>"
    )
    return (
        "headline",
        "Headline: probability per outcome class",
        warn
        + intro
        + _catastrophic_verdict(rows, mass, run.mission_hours)
        + headline_table(rows)
        + mass_table(mass)
        + grid_bound_table(run.summary, run.manifest)
        + severity_scheme_table(),
    )


def _catastrophic_verdict(rows: list[analysis.Headline], mass: dict[str, float], hours: float) -> str:
    """One sentence: catastrophic <= flown + unresolved, per flight and per FH, against its target."""
    h = next(r for r in rows if r.outcome == "catastrophic")
    unresolved = mass["pruned"] + mass["truncated"] + mass["errored"]
    bound = h.per_flight + unresolved
    verdict = "meets" if bound / hours <= h.target_fh else "does not meet"
    return (
        f'<p class="verdict"><b>Catastrophic &le; {bound:.3e} per flight</b> = {h.per_flight:.3e} flown + '
        f"{unresolved:.3e} unresolved (pruned {mass['pruned']:.3e}, truncated {mass['truncated']:.3e}, "
        f"errored {mass['errored']:.3e}); <b>&le; {bound / hours:.3e} per flight hour</b>, which {verdict} "
        f"the target of {h.target_fh:.0e} per flight hour.</p>"
    )


def event_tree(run: RunData) -> Section:
    intro = (
        "<p>The whole tree, folded: click a node to open it and to see its path, probabilities, "
        "outcome, deciding rule, metrics, mitigation and transient. Bar length: log10 of the "
        "probability per flight; colours: share of each outcome class. The search box matches "
        "fault names, times and phases (all words); the sums are over the leaves shown. The "
        "static figure after it is the printable view of the top of the tree.</p>"
    )
    parts = [intro, explorer_html(run), figure_html(tree_figure(run.branches))]
    for cls in analysis.SEVERE:
        paths = analysis.most_probable_paths(run, cls)
        parts.append(f"<h3>Most probable paths to {cls}</h3>")
        parts.append(
            paths_table(paths, run.mission_hours) if len(paths) else f"<p>No {cls} leaves.</p>"
        )
    return "tree", "Event tree and most probable paths", "".join(parts)


def contributors(run: RunData) -> Section:
    by_mode, by_phase = analysis.contributions(run, "modes"), analysis.contributions(run, "phase")
    parts = [
        figure_html(pareto_figure(by_mode, "fault mode")),
        contributors_table(by_mode, "fault modes"),
        figure_html(pareto_figure(by_phase, "mission phase")),
        contributors_table(by_phase, "mission phase"),
        figure_html(fault_time_map(run.branches, run.nominal)),
    ]
    return "contributors", "Contributors: fault modes and mission phases", "".join(parts)


def static_dynamic(run: RunData) -> Section:
    beta_table, beta_fig = beta_html(run.static_dynamic)
    parts = [
        "<h3>Fault tree vs DET</h3>",
        fta_html(run.fta, analysis.headline(run)),
        "<h3>FMECA beta vs DET</h3>",
        beta_table,
    ] + ([figure_html(beta_fig)] if beta_fig else []) + [hazards_html(run.summary)]
    return "static", "Static vs dynamic", "".join(parts)


def nominal(run: RunData) -> Section:
    figs = "".join(figure_html(f) for f in nominal_figures(run.nominal, run.manifest))
    return "nominal", "Nominal mission", figs


def envelope(run: RunData) -> Section:
    intro = (
        "<p>Where each of the vehicle's configurations (intact, and each rotor lost with the "
        "strategy its controller was designed for) flies steadily with margin, over speed and climb "
        "rate. A divert or land-now keeps to the band of the configuration flying: it slows to the "
        "fastest speed at which it may descend at the mission's rate before it descends.</p>"
    )
    return "envelope", "Degraded flight envelope", intro + figure_html(envelope_figure(run.manifest))


def single_failures(run: RunData) -> Section:
    singles = sf.single_faults(run.branches)
    cells = sf.matrix(singles)
    intro = (
        "<p>Every fault flown alone (the depth-1 branches), window by window. SC-VTOL.2510 asks that "
        "no single failure be catastrophic; SC-VTOL.2135 that the vehicle continue safe flight and "
        "landing after losing a lift or thrust unit. The matrix shows those losses (a rotor, its drive "
        "or shaft, an engine, the generator, an engine's clutch); the "
        "table below it every single fault, of any kind, that ends catastrophic in some window.</p>"
    )
    csfl = sf.continued_flight(cells)
    csfl_table = html_table(
        ["phase", "continued safe flight and landing after any single lift or thrust unit loss", "modes lost"],
        [[r.phase, "holds" if r.holds else "fails", r.lost_modes or "—"] for r in csfl.itertuples()],
        "A phase holds where no window of any single lift or thrust unit loss ends catastrophic (or in a "
        "simulation error).",
    ) if not csfl.empty else ""
    cat = sf.catastrophic_singles(singles, run.mission_hours)
    cat_table = html_table(
        ["single fault", "phases", "catastrophic windows", "windows flown", "probability [1/flight]",
         "probability [1/FH]"],
        [[r.mode, r.phases, num(r.windows, "{:.0f}"), num(r.of, "{:.0f}"), num(r.per_flight), num(r.per_fh)]
         for r in cat.itertuples()],
        "Single faults that end catastrophic: the probability of the fault in those windows.",
    ) if not cat.empty else '<p>No single fault ends catastrophic in any window of this run.</p>'
    return ("single-failures", "Single failures",
            intro + figure_html(sf.matrix_figure(cells)) + csfl_table + cat_table)


def sensitivity(run: RunData) -> Section:
    return what_buys_safety(run.sensitivities)


def transients(run: RunData) -> Section:
    parts = []
    for cls in analysis.SEVERE:
        ids = analysis.shown_branches(run, cls, n=len(run.branch_ts))
        parts.append(f"<h3>{cls}</h3>")
        figs = transient_figures(run.branches, run.branch_ts, ids, run.nominal)
        parts += [figure_html(f, f"transient-{b}") for b, f in zip(ids, figs)] or [
            f'<p class="na">No {cls} branch has a time series in this run.</p>'
        ]
    return "transients", "Transients of the recorded branches per class", "".join(parts)


def _scalar_rows(d: dict, skip: tuple[str, ...] = ()) -> list[list[str]]:
    return [
        [str(k), json.dumps(v) if isinstance(v, (dict, list)) else str(v)]
        for k, v in sorted(d.items())
        if k not in skip
    ]


def _catalog_table(run: RunData) -> str:
    ev = run.events
    if ev.empty:
        return "<p>No fault events in this run.</p>"
    ev = ev.assign(mode=ev["component"] + "." + ev["effect"])
    grouped = ev.groupby(["mode_id", "mode"], sort=True).agg(
        n=("branch_id", "size"), magnitude=("magnitude", "first"), duration=("duration", "first")
    )
    rows = [
        [mid, mode, num(r.n, "{:.0f}"), num(r.magnitude, "{:.3g}"), num(r.duration, "{:.3g}")]
        for (mid, mode), r in grouped.iterrows()
    ]
    return html_table(
        ["mode id", "component.effect", "branches started", "magnitude [-]", "duration [s]"],
        rows,
        "Fault modes that start a branch in this run (from events.parquet).",
    )


def details(run: RunData) -> Section:
    m = run.manifest
    command = m.get("command", "det run STUDY.toml")
    parts = [
        "<h3>Reproduction</h3>",
        f"<pre>{html.escape(str(command))}\ndet report {html.escape(str(run.run_dir.name))}</pre>",
        "<p>Same study file and seed give the same branches; "
        "<code>det report DIR</code> rebuilds this page "
        "from the run folder alone.</p><h3>Run</h3>",
        html_table(
            ["key", "value"],
            _scalar_rows(m, ("versions", "vehicle_params", "motor_efficiency_map")),
        ),
        "<h3>Versions</h3>",
        html_table(["package", "version"], _scalar_rows(m.get("versions", {}))),
        "<h3>Vehicle parameters</h3>",
        html_table(["parameter", "value"], _scalar_rows(m["vehicle_params"]))
        if m.get("vehicle_params")
        else '<p class="na">Vehicle parameters not available for this study '
        "(manifest has no vehicle_params).</p>",
        "<h3>Catalog</h3>",
        _catalog_table(run),
        "<h3>Study file as resolved (thresholds, branching)</h3>",
        f"<pre>{html.escape(run.study_text)}</pre>"
        if run.study_text
        else '<p class="na">study.toml not available in this run folder.</p>',
    ]
    return "details", "Study details", "".join(parts)


ALL = (headline, event_tree, contributors, static_dynamic, rate_data, parameter_samples, nominal, envelope,
       single_failures, sensitivity, transients, details)
