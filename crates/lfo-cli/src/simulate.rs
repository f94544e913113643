//! `lfo simulate` and `lfo validate`.

use crate::output::{Outputs, existing};
use anyhow::{Result, bail};
use clap::Args;
use lfo::agents::plane::PlaneStrategyKind;
use lfo::agents::{Behaviour as _, Strategy, StrategyKind};
use lfo::trace::{
    FileKind, RecordingWriter, Sensing, file_kind, read_traces, record_sensing,
    stage_sensed_training_traces, stage_traces,
};
use lfo::trace::{PlaneSensing, check_poses, record_plane};
use lfo::world::plane::{Heading, Plane, PlaneActions, PlaneSensor, PlaneSettings, Pose};
use lfo::world::{Map, Pos, Sensor, load_map, read_map, training_maps};
use std::path::{Path, PathBuf};

#[derive(Args)]
pub struct SimulateArgs {
    /// Map: a built-in name (see `lfo maps list`) or a map file.
    #[arg(long, default_value = "empty", conflicts_with = "training_set")]
    map: String,
    /// Strategy, by name (docs/strategies.md describes them; an unknown name prints the list).
    #[arg(long, default_value = "rnd_walk", conflicts_with = "training_set")]
    strategy: String,
    /// A behaviour that switches, instead of one strategy: `spiral:300,wall_follow:400,rnd_crash:500`
    /// runs each strategy (fresh) for its steps in turn, and the trace gets a `behaviour` column
    /// with the true label of each row (for `lfo segment`). The steps are the schedule's.
    #[arg(long, conflicts_with_all = ["strategy", "steps", "training_set"])]
    schedule: Option<String>,
    /// Number of observations to record (written as they are made: any number fits; at most
    /// 10000000 with --png).
    #[arg(long, default_value_t = 1500)]
    steps: usize,
    /// Seed of the agent's random stream (the master seed with --training-set).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Start cell as ROW,COL (default: the map's start, (1,1) on the thesis maps).
    #[arg(long, value_parser = parse_pos, conflicts_with = "training_set")]
    start: Option<Pos>,
    /// Write the thesis's training set instead: every strategy on the six training maps, one file
    /// per strategy (<strategy>.csv in the --out folder) with an `episode` column.
    #[arg(long)]
    training_set: bool,
    /// The world: `grid` (the thesis's) or `continuous` (docs/continuous.md: a disc-shaped robot
    /// with a real position and heading, moving forward and rotating; the trace gets `x,y,heading`
    /// columns).
    #[arg(long, value_enum, default_value_t = World::Grid)]
    world: World,
    /// What the trace records. Grid: `bits4` (the default: the thesis's four obstacle bits),
    /// `ring8` (the neighbours and the diagonals) or `range3` (per direction the distance to the
    /// nearest obstacle: 1, 2-3, 4+); the thesis's strategies act on bits4 whatever the sensor, so
    /// the run is the same. Continuous: any of `bump` (the bumpers), `rays` (five range rays over
    /// +-90 degrees, each near/mid/far) and `compass` (the heading in 8 sectors), joined by commas;
    /// the default `bump,rays` is what the continuous strategies act on.
    #[arg(long)]
    sensor: Option<String>,
    /// Continuous world: the robot's radius in cells (default 0.35).
    #[arg(long)]
    radius: Option<f64>,
    /// Continuous world: the length of a forward move in cells (default 0.25).
    #[arg(long)]
    forward: Option<f64>,
    /// Output trace file (a folder with --training-set).
    #[arg(long)]
    out: PathBuf,
    /// Also draw the trajectory (path and visit heat) on the map as a PNG picture into this file.
    #[arg(long, conflicts_with = "training_set")]
    png: Option<PathBuf>,
}

pub fn parse_pos(s: &str) -> Result<Pos, String> {
    let bad = || format!("'{s}': expected ROW,COL (two whole numbers, e.g. 1,1)");
    let (r, c) = s.split_once(',').ok_or_else(bad)?;
    Ok(Pos::new(
        r.trim().parse().map_err(|_| bad())?,
        c.trim().parse().map_err(|_| bad())?,
    ))
}

/// Which world `simulate` runs.
#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum World {
    Grid,
    Continuous,
}

/// The continuous world's settings: the defaults, with the radius and forward step given.
pub fn plane_settings(radius: Option<f64>, forward: Option<f64>) -> PlaneSettings {
    let defaults = PlaneSettings::default();
    PlaneSettings {
        radius: radius.unwrap_or(defaults.radius),
        step: forward.unwrap_or(defaults.step),
        ..defaults
    }
}

impl SimulateArgs {
    /// The grid sensor named by `--sensor` (bits4 without it).
    fn grid_sensor(&self) -> Result<Sensor> {
        Ok(self.sensor.as_deref().unwrap_or("bits4").parse()?)
    }
}

pub fn run(a: SimulateArgs) -> Result<()> {
    if a.steps == 0 {
        bail!("--steps must be at least 1");
    }
    if a.world == World::Continuous {
        return continuous(&a);
    }
    if a.radius.is_some() || a.forward.is_some() {
        bail!(
            "--radius and --forward are settings of the continuous world: add --world continuous"
        );
    }
    if a.training_set {
        return training_set(&a);
    }
    let map = load_map(&a.map)?;
    if let Some(text) = &a.schedule {
        return scheduled(&a, &map, &lfo::agents::Schedule::parse(text)?);
    }
    let kind: StrategyKind = a.strategy.parse()?;
    let mut outputs = Outputs::new(existing(&a.map));
    outputs.declare(&a.out)?;
    if let Some(path) = &a.png {
        outputs.declare(path)?;
        crate::check_drawable(&map, a.steps)?;
    }
    let mut agent = kind.build(a.seed);
    let sensor = a.grid_sensor()?;
    let path = if sensor == Sensor::Bits4 {
        stage_recording(
            &mut outputs,
            &a.out,
            &map,
            &mut agent,
            a.start,
            a.steps,
            a.seed,
            a.png.is_some(),
        )?
    } else {
        // The streaming writer has the thesis's columns only: another sensor's trace is recorded
        // in memory and written whole.
        let sensing = Sensing {
            acts_on: Sensor::Bits4,
            records: sensor,
        };
        let trace = record_sensing(&map, &mut agent, sensing, a.start, a.steps, a.seed)?;
        outputs.stage(stage_traces(&a.out, std::slice::from_ref(&trace))?);
        trace.positions.unwrap_or_default()
    };
    if let Some(png) = &a.png {
        let title = format!("{kind} on {}, {} steps", map.name(), a.steps);
        let figure = lfo::report::plot::map_figure(&map, Some(&path), &title)?;
        outputs.stage_bytes(png, &figure.png)?;
    }
    outputs.commit()?;
    if let Some(png) = &a.png {
        eprintln!("wrote {}", png.display());
    }
    eprintln!(
        "wrote {} ({} observations of {kind} on {}{})",
        a.out.display(),
        a.steps,
        map.name(),
        match sensor {
            Sensor::Bits4 => String::new(),
            s => format!(", sensor {s}"),
        }
    );
    Ok(())
}

/// `simulate --world continuous`: one strategy's run, in memory, written whole (a pose is 24 bytes
/// a step).
fn continuous(a: &SimulateArgs) -> Result<()> {
    if a.training_set || a.schedule.is_some() {
        bail!(
            "--training-set and --schedule are the grid world's; --world continuous runs one strategy"
        );
    }
    let map = load_map(&a.map)?;
    let plane = Plane::new(&map, plane_settings(a.radius, a.forward))?;
    let sensing = PlaneSensing {
        acts_on: PlaneSensor::default(),
        records: a.sensor.as_deref().unwrap_or("bump,rays").parse()?,
    };
    let kind = PlaneStrategyKind::by_name(&a.strategy)?;
    let mut agent = kind.build_for(&sensing.acts_on.schema(plane.actions())?, a.seed)?;
    let mut outputs = Outputs::new(existing(&a.map));
    outputs.declare(&a.out)?;
    if let Some(path) = &a.png {
        outputs.declare(path)?;
    }
    let start = a.start.map(|p| Pose::at_cell(p, Heading::RIGHT));
    let trace = record_plane(&plane, &mut agent, &sensing, start, a.steps, a.seed)?;
    outputs.stage(stage_traces(&a.out, std::slice::from_ref(&trace))?);
    if let Some(png) = &a.png {
        let title = format!("{kind} on {}, {} steps", map.name(), a.steps);
        let poses = trace.poses.as_deref().unwrap_or_default();
        let figure = lfo::report::plot::plane_figure(&map, &[(kind.title(), poses)], &title)?;
        outputs.stage_bytes(png, &figure.png)?;
    }
    outputs.commit()?;
    if let Some(png) = &a.png {
        eprintln!("wrote {}", png.display());
    }
    eprintln!(
        "wrote {} ({} observations of continuous {kind} on {}, sensor {})",
        a.out.display(),
        a.steps,
        map.name(),
        sensing.records
    );
    Ok(())
}

/// `simulate --schedule`: the switching agent's trace, in memory (a schedule is as long as its parts),
/// labelled row by row.
fn scheduled(a: &SimulateArgs, map: &Map, schedule: &lfo::agents::Schedule) -> Result<()> {
    let mut outputs = Outputs::new(existing(&a.map));
    outputs.declare(&a.out)?;
    if let Some(path) = &a.png {
        outputs.declare(path)?;
        crate::check_drawable(map, schedule.steps())?;
    }
    let sensing = Sensing {
        acts_on: Sensor::Bits4,
        records: a.grid_sensor()?,
    };
    let mut agent = schedule.agent(a.seed);
    let trace = record_sensing(map, &mut agent, sensing, a.start, schedule.steps(), a.seed)?
        .scheduled(schedule);
    outputs.stage(stage_traces(&a.out, std::slice::from_ref(&trace))?);
    if let Some(png) = &a.png {
        let title = format!("schedule on {}, {} steps", map.name(), trace.len());
        let path = trace.positions.as_deref();
        let figure = lfo::report::plot::map_figure(map, path, &title)?;
        outputs.stage_bytes(png, &figure.png)?;
    }
    outputs.commit()?;
    eprintln!(
        "wrote {} ({} observations on {}: {})",
        a.out.display(),
        trace.len(),
        map.name(),
        schedule
            .parts()
            .iter()
            .map(|(k, n)| format!("{k} {n}"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    Ok(())
}

/// Records `agent` straight into the trace file `out` (staged in `outputs`): memory stays bounded
/// whatever the number of steps. Returns the path taken when `keep_path` (for a picture).
#[allow(clippy::too_many_arguments)]
pub fn stage_recording<S: Strategy + ?Sized>(
    outputs: &mut Outputs,
    out: &Path,
    map: &Map,
    agent: &mut S,
    start: Option<Pos>,
    steps: usize,
    seed: u64,
    keep_path: bool,
) -> Result<Vec<Pos>> {
    let mut path = Vec::new();
    let name = out.display().to_string();
    let staged = lfo::fsio::stage(out, |w| {
        let mut writer = RecordingWriter::new(w, &name, false);
        writer.record(map, agent, start, steps, seed, None, |p| {
            if keep_path {
                path.push(p);
            }
        })?;
        writer.finish()
    })?;
    outputs.stage(staged);
    Ok(path)
}

/// `--training-set`: one file per strategy in the `--out` folder, all or none.
fn training_set(a: &SimulateArgs) -> Result<()> {
    lfo::fsio::check_output_dir(&a.out)?;
    let maps = training_maps();
    let sensor = a.grid_sensor()?;
    let paths: Vec<PathBuf> = StrategyKind::all()
        .iter()
        .map(|k| a.out.join(format!("{}.csv", k.name())))
        .collect();
    let created = lfo::fsio::create_output_dir(&a.out)?;
    let result = (|| {
        let mut outputs = Outputs::new(None);
        for (&kind, path) in StrategyKind::all().iter().zip(&paths) {
            outputs.declare(path)?;
            outputs.stage(stage_sensed_training_traces(
                path, kind, &maps, a.steps, a.seed, sensor,
            )?);
        }
        outputs.commit()
    })();
    if result.is_err() && created {
        // Only our temporary files were in it, and they are gone.
        let _ = std::fs::remove_dir(&a.out);
    }
    result?;
    for path in &paths {
        eprintln!(
            "wrote {} ({} observations in {} episodes)",
            path.display(),
            a.steps * maps.len(),
            maps.len()
        );
    }
    Ok(())
}

#[derive(Args)]
pub struct ValidateArgs {
    /// A map file (.txt, .map, or .csv with an `obstacle` column), a trace file (.csv) or a model
    /// file (JSON, from `lfo train`).
    file: PathBuf,
    /// Check a trace's perceptions and moves against this map (built-in name or file). A
    /// continuous trace's poses are checked against the motion rule (to within 1e-6 cells) with
    /// the robot of --radius and --forward and the angles its action names give.
    #[arg(long)]
    map: Option<String>,
    /// Continuous traces: the robot's radius in cells (default 0.35).
    #[arg(long)]
    radius: Option<f64>,
    /// Continuous traces: the length of a forward move in cells (default 0.25).
    #[arg(long)]
    forward: Option<f64>,
}

pub fn validate(a: ValidateArgs) -> Result<()> {
    match file_kind(&a.file)? {
        FileKind::Map => {
            if a.map.is_some() {
                bail!(
                    "--map checks a trace file, and {} is a map",
                    a.file.display()
                );
            }
            let map = read_map(&a.file)?;
            println!(
                "{}: ok: map '{}', {} x {}, {} free cells, start {}{}",
                a.file.display(),
                map.name(),
                map.rows(),
                map.cols(),
                map.free_cells(),
                map.start()?,
                if map.is_connected() {
                    ""
                } else {
                    " (some free cells cannot be reached from the start)"
                }
            );
        }
        FileKind::Model => {
            if a.map.is_some() {
                bail!(
                    "--map checks a trace file, and {} is an lfo model file",
                    a.file.display()
                );
            }
            let model = lfo::learn::AnyModel::load(&a.file)?;
            println!(
                "{}: ok: lfo model file ({} '{}', {}), not a trace",
                a.file.display(),
                model.kind(),
                model.label(),
                model.memory()
            );
        }
        FileKind::Trace => {
            let map = a.map.as_deref().map(load_map).transpose()?;
            let traces = read_traces(&a.file, map.as_ref())?;
            let n: usize = traces.iter().map(|t| t.len()).sum();
            let checked = match &map {
                Some(m) if traces.iter().all(|t| t.poses.is_some()) => {
                    check_plane_traces(&a, m, &traces)?;
                    format!(
                        ", poses consistent with the motion rule on map '{}' (perceptions not \
                         checked)",
                        m.name()
                    )
                }
                Some(m) if traces.iter().all(|t| t.positions.is_some()) => {
                    match traces.first().map(|t| &t.schema) {
                        Some(s) if Sensor::of_schema(s).is_none() => format!(
                            ", positions and moves consistent with map '{}' (schema '{}' is no \
                             built-in sensor's: perceptions not checked)",
                            m.name(),
                            s.name()
                        ),
                        _ => format!(", consistent with map '{}'", m.name()),
                    }
                }
                Some(_) => ", no positions to check against the map".to_owned(),
                None => String::new(),
            };
            println!(
                "{}: ok: trace file, {} episode(s), {n} observations{checked}",
                a.file.display(),
                traces.len()
            );
        }
    }
    Ok(())
}

/// `validate --map` of continuous traces: each one's poses against the motion rule. A file of one
/// trace names the line (after the header); one of several names the episode and step.
fn check_plane_traces(a: &ValidateArgs, map: &Map, traces: &[lfo::trace::Trace]) -> Result<()> {
    let file = a.file.display().to_string();
    for (e, trace) in traces.iter().enumerate() {
        let actions = PlaneActions::from_names(trace.schema.action_names())?;
        let settings = PlaneSettings {
            angles: actions.angles().to_vec(),
            ..plane_settings(a.radius, a.forward)
        };
        let plane = Plane::new(map, settings)?;
        let episode = trace.meta.episode.clone().unwrap_or_else(|| e.to_string());
        check_poses(trace, &plane, |t| {
            if traces.len() == 1 {
                format!("{file}:{}", t + 2)
            } else {
                format!("{file}: episode {episode}, step {t}")
            }
        })?;
    }
    Ok(())
}
