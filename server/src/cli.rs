//! The `mothership` command line: `mothership plan ...` (the server flags come later).

use std::io::Write;
use std::process::ExitCode;

use anyhow::Context;
use clap::{Args, Parser, Subcommand};
use skimmer_proto::{Fleet, PlanRequest, PlannerParams};

use crate::plan;

/// The mothership of the skimmer fleet.
#[derive(Debug, Parser)]
#[command(name = "mothership", version, about)]
pub struct Cli {
    /// what to do; without a subcommand the server runs (not implemented yet)
    #[command(subcommand)]
    pub command: Option<Command>,
}

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Plan coverage runs for a trash map and print them
    Plan(PlanArgs),
}

/// `mothership plan`
#[derive(Debug, Args)]
pub struct PlanArgs {
    /// trash map: local JSON (`"frame": "local"`) or GeoJSON FeatureCollection
    #[arg(long)]
    pub map: String,
    /// fleet JSON (`{"robots": [...]}`); default: the mothership's 3 robots of 500 kg
    #[arg(long)]
    pub fleet: Option<String>,
    /// print the Plan as JSON instead of a summary
    #[arg(long)]
    pub json: bool,
    /// also draw the plan into this SVG file
    #[arg(long)]
    pub plot: Option<String>,
    /// minimum look-ahead of the robots' pure pursuit, for the time estimate [m]
    #[arg(long, default_value_t = PlannerParams::default().l_min_m)]
    pub l_min: f64,
    /// maximum look-ahead, for the time estimate [m]
    #[arg(long, default_value_t = PlannerParams::default().l_max_m)]
    pub l_max: f64,
}

/// Runs the parsed command line; errors are printed on one line.
pub fn main(cli: Cli) -> ExitCode {
    match cli.command {
        None => {
            eprintln!("error: the server is not implemented yet; use `mothership plan`");
            ExitCode::from(2)
        }
        Some(Command::Plan(args)) => match run_plan(&args) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("error: {e:#}");
                ExitCode::FAILURE
            }
        },
    }
}

/// `mothership plan`: load, plan, print, plot.
pub fn run_plan(args: &PlanArgs) -> anyhow::Result<()> {
    let text =
        std::fs::read_to_string(&args.map).with_context(|| format!("reading {}", args.map))?;
    let loaded = plan::load::map_from_str(&text).with_context(|| args.map.clone())?;
    let fleet = match &args.fleet {
        Some(f) => {
            let t = std::fs::read_to_string(f).with_context(|| format!("reading {f}"))?;
            plan::load::fleet_from_str(&t).with_context(|| f.clone())?
        }
        None => Fleet::default(),
    };
    let req = PlanRequest {
        map: loaded.map.clone(),
        fleet,
        params: PlannerParams {
            l_min_m: args.l_min,
            l_max_m: args.l_max,
        },
    };
    let planned =
        plan::plan_detailed(&req, &|i| loaded.label(i)).with_context(|| args.map.clone())?;
    let p = &planned.plan;
    if let Some(svg) = &args.plot {
        plan::plot::plot_svg(&req.map, p, svg)?;
    }
    let mut out = std::io::stdout().lock();
    if args.json {
        serde_json::to_writer_pretty(&mut out, p)?;
        writeln!(out)?;
    } else {
        let t = &p.totals;
        writeln!(
            out,
            "{} regions, {:.0} m² of trash, {:.1} kg; {} runs, {} lanes, {:.0} m in all",
            req.map.regions.len(),
            t.area_m2,
            t.trash_kg,
            t.run_count,
            t.lane_count,
            t.total_length_m
        )?;
        writeln!(
            out,
            "covered {:.2} % of the trash area; makespan {:.0} s (greedy longest-first: {:.0} s)",
            100.0 * t.covered_fraction,
            t.makespan_s,
            planned.greedy_makespan_s
        )?;
        for r in &p.robots {
            let kg: f64 = r.runs.iter().map(|x| x.trash_kg).sum();
            writeln!(
                out,
                "  {}: {} runs, {:.1} kg, {:.0} m, back after {:.0} s",
                r.robot_id,
                r.runs.len(),
                kg,
                r.length_m,
                r.time_s
            )?;
        }
    }
    Ok(())
}
