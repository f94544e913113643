//! Traces: the observations `(x_t, y_t)` of one run, with positions (grid cells) or poses (the
//! continuous world's) when they are known.
//!
//! [`record`] runs an agent on a map; [`csv`](self::csv) reads and writes the spec's trace files.

pub mod csv;
mod files;
mod options;
pub mod parquet;
mod plane;

pub use self::csv::{
    RecordingWriter, TraceReader, read_traces_str, read_traces_str_with, stage_traces,
    write_traces, write_traces_to,
};
pub use files::{
    FileKind, file_kind, sensed_training_traces, stage_sensed_training_traces,
    stage_training_traces, training_traces,
};
pub use options::{ReadReport, TraceOptions};
pub use plane::{POSE_TOLERANCE, PlaneSensing, check_poses, record_plane, record_plane_with};

/// Reads every trace of a trace file, CSV or Parquet (told by its first four bytes, `PAR1`, not
/// by its name), checking each against `map` when given.
pub fn read_traces(path: &std::path::Path, map: Option<&crate::world::Map>) -> Result<Vec<Trace>> {
    if parquet::is_parquet(path) {
        Ok(parquet::read_traces_with(path, &TraceOptions::map(map))?.traces)
    } else {
        csv::read_traces(path, map)
    }
}

/// Reads every trace of a trace file of any schema, CSV or Parquet, with `options` (docs/formats.md
/// gives the rules; a Parquet file states its schema, which `options` may project or recode).
pub fn read_traces_with(path: &std::path::Path, options: &TraceOptions) -> Result<ReadReport> {
    if parquet::is_parquet(path) {
        parquet::read_traces_with(path, options)
    } else {
        csv::read_traces_with(path, options)
    }
}

use crate::agents::{Context, Cursor, MemoryModel, Strategy};
use crate::error::{Error, Result};
use crate::world::plane::{Heading, Pose};
use crate::world::{Action, MAX_ACTIONS, Map, Perception, Pos, Schema, Sensor};
use std::sync::Arc;

/// One step of a trace: what the agent perceived and what it did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Observation {
    pub perception: Perception,
    pub action: Action,
}

impl Observation {
    pub fn new(perception: Perception, action: Action) -> Self {
        Observation { perception, action }
    }

    /// The pair as one code `x * |Y| + y` (`x * 5 + y`, 0..80, for the thesis's sensor).
    pub fn code(self, action_count: usize) -> usize {
        self.perception.index() * action_count + self.action.index()
    }
}

/// Calls `f(t, c_t, o_t)` for every step of `observations`, `c_t` the context `memory` sees at step
/// `t` (the perception `x_t` included, the action `y_t` not). The one loop over a trace's contexts:
/// a memory of at most 64 bits is followed by a [`ContextCursor`], a wider one by a window.
#[inline(always)]
pub fn for_each_context(
    memory: MemoryModel,
    observations: &[Observation],
    mut f: impl FnMut(usize, Context, Observation),
) {
    match memory.cursor() {
        // The thesis's sensor (5 bits a perception, 3 an action) at its three memories.
        Some(cursor) => {
            if let Some(c) = cursor.shaped::<5, 3, 1, 0>() {
                follow(c, observations, f)
            } else if let Some(c) = cursor.shaped::<5, 3, 2, 0>() {
                follow(c, observations, f)
            } else if let Some(c) = cursor.shaped::<5, 3, 2, 1>() {
                follow(c, observations, f)
            } else {
                follow(cursor, observations, f)
            }
        }
        None => {
            let mut window = memory.window();
            for (t, &o) in observations.iter().enumerate() {
                window.push_perception(o.perception);
                f(t, memory.context(&window), o);
                window.push_action(o.action);
            }
        }
    }
}

/// [`for_each_context`]'s loop, over one kind of cursor.
#[inline(always)]
fn follow(
    mut cursor: impl Cursor,
    observations: &[Observation],
    mut f: impl FnMut(usize, Context, Observation),
) {
    for (t, &o) in observations.iter().enumerate() {
        cursor.push_perception(o.perception);
        f(t, cursor.context(), o);
        cursor.push_action(o.action);
    }
}

/// Labels a trace file may carry in extra columns.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct TraceMeta {
    /// The `episode` column's value, when the file has one.
    pub episode: Option<String>,
    /// The `strategy` column's value (the behaviour's label).
    pub strategy: Option<String>,
    /// The `map` column's value.
    pub map: Option<String>,
    /// The `behaviour` column, one label per row, as runs: which behaviour was active when (a
    /// trace whose agent switched, from `lfo simulate --schedule`). Empty without the column.
    pub behaviour: Vec<Span>,
}

/// A run of rows with one `behaviour` label: from step `start` to the next span's start (or the
/// trace's end).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Span {
    pub start: usize,
    pub label: String,
}

impl TraceMeta {
    /// The `behaviour` label of step `t`, if the trace has them.
    pub fn behaviour_at(&self, t: usize) -> Option<&str> {
        let i = self.behaviour.partition_point(|s| s.start <= t);
        i.checked_sub(1).map(|i| self.behaviour[i].label.as_str())
    }
}

/// A sequence of observations `o_1 .. o_m` of one schema, and the positions or poses they were
/// made at when known.
///
/// Not `Eq`: a pose's coordinates are floating-point numbers.
#[derive(Debug, Clone, PartialEq)]
pub struct Trace {
    pub observations: Vec<Observation>,
    /// `positions[t]` is `p_t`, where `x_t` was perceived; as long as `observations` when present.
    pub positions: Option<Vec<Pos>>,
    /// `poses[t]` is the robot's pose when `x_t` was perceived (continuous world); as long as
    /// `observations` when present.
    pub poses: Option<Vec<Pose>>,
    pub meta: TraceMeta,
    /// What the perceptions and actions are (shared by every trace of a file).
    pub schema: Arc<Schema>,
}

impl Default for Trace {
    fn default() -> Trace {
        Trace {
            observations: Vec::new(),
            positions: None,
            poses: None,
            meta: TraceMeta::default(),
            schema: bits4_schema(),
        }
    }
}

/// The thesis's schema, one shared copy: traces of the thesis's sensor point at it.
pub fn bits4_schema() -> Arc<Schema> {
    Schema::shared_bits4()
}

/// The schema a set of traces shares: the thesis's sensor for no trace, else the first trace's, and
/// an error naming the difference when another trace has another.
pub fn common_schema(traces: &[Trace]) -> Result<Arc<Schema>> {
    let Some(first) = traces.first() else {
        return Ok(bits4_schema());
    };
    for (i, t) in traces.iter().enumerate().skip(1) {
        if !Arc::ptr_eq(&t.schema, &first.schema)
            && let Some(d) = first.schema.difference(&t.schema)
        {
            return Err(Error::Invalid(format!(
                "trace {} cannot be used with trace 1: {d}",
                i + 1
            )));
        }
    }
    Ok(first.schema.clone())
}

/// The schema traces share, once they are checked to be writable in a trace file: every trace has
/// a position and a pose per observation or none, poses of finite coordinates (what a reader
/// takes back), and only the schema's perceptions and actions (the unknown perception has no
/// feature values to write).
pub fn writable_schema(traces: &[Trace]) -> Result<Arc<Schema>> {
    let schema = common_schema(traces)?;
    let (perceptions, actions) = (schema.perception_count(), schema.action_count());
    for (i, t) in traces.iter().enumerate() {
        let lengths = [
            ("positions", t.positions.as_ref().map(Vec::len)),
            ("poses", t.poses.as_ref().map(Vec::len)),
        ];
        for (what, len) in lengths {
            if let Some(n) = len
                && n != t.observations.len()
            {
                return Err(Error::Invalid(format!(
                    "trace {i} has {n} {what} for {} observations",
                    t.observations.len()
                )));
            }
        }
        if let Some((step, pose)) = t
            .poses
            .iter()
            .flatten()
            .enumerate()
            .find(|(_, p)| !(p.x.is_finite() && p.y.is_finite()))
        {
            return Err(Error::Invalid(format!(
                "trace {i}, step {step} has pose {pose}: expected finite coordinates"
            )));
        }
        if let Some(step) = t
            .observations
            .iter()
            .position(|o| o.perception.code() >= perceptions || o.action.index() >= actions)
        {
            let name = schema.name();
            let what = if t.observations[step].perception.code() >= perceptions {
                format!(
                    "a perception outside schema '{name}' (an unknown value has no name to write)"
                )
            } else {
                format!("an action schema '{name}' does not list")
            };
            return Err(Error::Invalid(format!("trace {i}, step {step} has {what}")));
        }
    }
    Ok(schema)
}

/// Columns a trace file has all of or none: a position's, a pose's.
struct ColumnGroup<const N: usize> {
    names: [&'static str; N],
    /// Why, for the error on a file with some of them.
    rule: &'static str,
}

const POSITION_COLUMNS: ColumnGroup<2> = ColumnGroup {
    names: ["row", "col"],
    rule: "positions need both row and col, or neither",
};

const POSE_COLUMNS: ColumnGroup<3> = ColumnGroup {
    names: ["x", "y", "heading"],
    rule: "poses need x, y and heading together, or none of them",
};

impl<const N: usize> ColumnGroup<N> {
    /// The group's columns from where each was `found` in a file (in the order of `names`):
    /// `None` when none was; for some, the message naming the first found and the first missing.
    fn all_or_none(
        &self,
        found: [Option<usize>; N],
    ) -> std::result::Result<Option<[usize; N]>, String> {
        let first = |present: bool| {
            let i = found.iter().position(|f| f.is_some() == present)?;
            Some(self.names[i])
        };
        match (first(true), first(false)) {
            (None, _) => Ok(None),
            (Some(_), None) => Ok(Some(found.map(|f| f.expect("every column found")))),
            (Some(has), Some(lacks)) => {
                Err(format!("column '{has}' without '{lacks}': {}", self.rule))
            }
        }
    }
}

/// What a trace file's `x` and `y` must hold, for the errors of both readers.
const EXPECTED_COORDINATE: &str = "a finite number";
/// What a trace file's `heading` must hold.
const EXPECTED_HEADING: &str = "whole degrees 0 to 359";

/// The heading of a trace file's `heading` value, `None` outside `0..360`. Not taken modulo 360 as
/// [`Heading::new`] does: the writers never write 360 or -90, so such a value is a mistake, not a
/// turn.
fn file_heading(degrees: i64) -> Option<Heading> {
    (0..360).contains(&degrees).then(|| Heading::new(degrees))
}

/// Whether a trace file of `traces` has the pose columns: when every trace has poses, and there is
/// a trace (a file of no trace keeps the header it always had).
fn writes_poses(traces: &[Trace]) -> bool {
    !traces.is_empty() && traces.iter().all(|t| t.poses.is_some())
}

impl Trace {
    /// Gives back the spare room the trace's vectors grew by (a reader's, when the trace ends: a
    /// trace is kept, trained on and scored, long after it is read).
    pub fn shrink_to_fit(&mut self) {
        self.observations.shrink_to_fit();
        if let Some(p) = &mut self.positions {
            p.shrink_to_fit();
        }
        if let Some(p) = &mut self.poses {
            p.shrink_to_fit();
        }
    }

    pub fn len(&self) -> usize {
        self.observations.len()
    }

    pub fn is_empty(&self) -> bool {
        self.observations.is_empty()
    }

    /// The same trace with these labels.
    pub fn labelled(
        mut self,
        strategy: Option<&str>,
        map: Option<&str>,
        episode: Option<&str>,
    ) -> Self {
        self.meta = TraceMeta {
            episode: episode.map(str::to_owned),
            strategy: strategy.map(str::to_owned),
            map: map.map(str::to_owned),
            behaviour: std::mem::take(&mut self.meta.behaviour),
        };
        self
    }

    /// The same trace with its steps labelled by the schedule that made it (the `behaviour`
    /// column).
    pub fn scheduled(mut self, schedule: &crate::agents::Schedule) -> Self {
        self.meta.behaviour = schedule
            .starts()
            .filter(|&(_, start)| start < self.len())
            .map(|(k, start)| Span {
                start,
                label: k.name().to_owned(),
            })
            .collect();
        // Two parts of one strategy in a row are one span.
        self.meta.behaviour.dedup_by(|b, a| a.label == b.label);
        self
    }

    /// Checks the trace against a map: every position is a free cell, every perception is what the
    /// map shows there, and every position follows from the one before and its action. `first_line`
    /// is the file line of step 0, so errors name the line a user sees.
    pub fn check_against(&self, map: &Map, file: &str, first_line: usize) -> Result<()> {
        let Some(positions) = &self.positions else {
            return Ok(());
        };
        let mut check = MapCheck::for_schema(map, &self.schema);
        for (t, (&p, &o)) in positions.iter().zip(&self.observations).enumerate() {
            check.step(p, o, file, first_line + t)?;
        }
        Ok(())
    }
}

/// The map rules for a trace with positions, one step at a time, so that a streaming reader and
/// [`Trace::check_against`] share one implementation.
///
/// The perception is checked against the map when the trace's schema is a built-in sensor's (it is
/// what [`Sensor::perceive`] gives at the position); a trace of another schema (a foreign robot's
/// features) is checked for positions and moves only, since the map cannot say what it perceives.
#[derive(Debug, Clone)]
pub struct MapCheck<'m> {
    map: &'m Map,
    /// The sensor the trace's perceptions are from, when its schema is a built-in one.
    sensor: Option<Sensor>,
    /// The trace's schema, to name the features an error is about.
    schema: Arc<Schema>,
    previous: Option<(Pos, Action)>,
}

impl<'m> MapCheck<'m> {
    /// A checker at the start of a trace of the thesis's sensor.
    pub fn new(map: &'m Map) -> Self {
        MapCheck::for_schema(map, &bits4_schema())
    }

    /// A checker at the start of a trace of `schema`.
    pub fn for_schema(map: &'m Map, schema: &Arc<Schema>) -> Self {
        MapCheck {
            map,
            sensor: Sensor::of_schema(schema),
            schema: schema.clone(),
            previous: None,
        }
    }

    /// The map this checker checks against.
    pub fn map(&self) -> &'m Map {
        self.map
    }

    /// Forgets the previous step: the next step starts a new trace.
    pub fn restart(&mut self) {
        self.previous = None;
    }

    /// Checks the next step of the trace: observation `o` made at `p`, read from `line` of `file`.
    /// On error the checker is left as it was.
    pub fn step(&mut self, p: Pos, o: Observation, file: &str, line: usize) -> Result<()> {
        let map = self.map;
        if !map.contains(p) {
            return Err(Error::at(
                file,
                line,
                format!(
                    "position {p} is outside map '{}' of {} x {} cells",
                    map.name(),
                    map.rows(),
                    map.cols()
                ),
            ));
        }
        if map.is_obstacle(p) {
            return Err(Error::at(
                file,
                line,
                format!(
                    "position {p} is an obstacle of map '{}': expected a free cell",
                    map.name()
                ),
            ));
        }
        if let Some((before, action)) = self.previous {
            let expected = map.step(before, action);
            if expected != p {
                return Err(Error::at(
                    file,
                    line,
                    format!(
                        "position {p} does not follow from the previous step: {before} then \
                         '{action}' leads to {expected}"
                    ),
                ));
            }
        }
        match self.sensor {
            // The thesis's sensor reads the map's own table: the reader's hot path.
            Some(Sensor::Bits4) => {
                let seen = map.perceive(p);
                if seen != o.perception {
                    return Err(Error::at(file, line, self.contradiction(p, seen, o)));
                }
            }
            Some(sensor) => {
                let seen = sensor.perceive(map, p);
                if seen != o.perception {
                    return Err(Error::at(file, line, self.contradiction(p, seen, o)));
                }
            }
            None => {}
        }
        self.previous = Some((p, o.action));
        Ok(())
    }

    /// The message for a perception `o` the map contradicts (it gives `seen` at `p`): the features
    /// that differ by name, then both perceptions.
    fn contradiction(&self, p: Pos, seen: Perception, o: Observation) -> String {
        let schema = &self.schema;
        let (Some(ours), Some(theirs)) = (schema.decode(seen), schema.decode(o.perception)) else {
            return format!(
                "perception code {} is not one of schema '{}': at {p} the map gives {}",
                o.perception.code(),
                schema.name(),
                schema.perception_text(seen)
            );
        };
        let which: Vec<&str> = schema
            .features()
            .iter()
            .zip(ours.iter().zip(&theirs))
            .filter(|(_, (a, b))| a != b)
            .map(|(f, _)| f.name.as_str())
            .collect();
        if schema.is_bits4() {
            // The thesis's message, as before the schemas.
            return format!(
                "perception '{}' contradicts the map: at {p} the map gives {seen} \
                 (up,down,left,right), the trace {}",
                which.join("', '"),
                o.perception
            );
        }
        format!(
            "perception '{}' contradicts the map: at {p} the {} sensor gives {}, the trace {}",
            which.join("', '"),
            schema.name(),
            schema.perception_text(seen),
            schema.perception_text(o.perception)
        )
    }
}

/// Runs `agent` on `map` for `steps` steps from `start` (the map's start when `None`), after
/// resetting it with `seed`, and records the trace with positions.
pub fn record<S: Strategy + ?Sized>(
    map: &Map,
    agent: &mut S,
    start: Option<Pos>,
    steps: usize,
    seed: u64,
) -> Result<Trace> {
    record_sensing(map, agent, Sensing::default(), start, steps, seed)
}

/// [`record`] with built-in sensors (see [`record_sensed`]); the trace's schema is the recording
/// sensor's.
pub fn record_sensing<S: Strategy + ?Sized>(
    map: &Map,
    agent: &mut S,
    sensing: Sensing,
    start: Option<Pos>,
    steps: usize,
    seed: u64,
) -> Result<Trace> {
    // A trace too long for memory is an error, not an abort (streaming has no limit: see
    // `record_with`).
    let too_long = |_| {
        Error::Invalid(format!(
            "a trace of {steps} steps does not fit in memory ({} bytes per step)",
            std::mem::size_of::<Observation>() + std::mem::size_of::<Pos>()
        ))
    };
    let mut observations = Vec::new();
    observations.try_reserve_exact(steps).map_err(too_long)?;
    let mut positions = Vec::new();
    positions.try_reserve_exact(steps).map_err(too_long)?;
    record_sensed(map, agent, sensing, start, steps, seed, |p, o| {
        observations.push(o);
        positions.push(p);
        Ok(())
    })?;
    let schema = match sensing.records {
        Sensor::Bits4 => bits4_schema(),
        other => Arc::new(other.schema()),
    };
    Ok(Trace {
        observations,
        positions: Some(positions),
        poses: None,
        meta: TraceMeta {
            episode: None,
            strategy: Some(agent.name().to_owned()),
            map: Some(map.name().to_owned()),
            behaviour: Vec::new(),
        },
        schema,
    })
}

/// Which built-in sensor an agent acts on, and which one the trace records. The thesis's strategies
/// act on `bits4` (their bumper) whatever the recording sensor; a clone acts on the sensor of the
/// schema it was trained on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Sensing {
    pub acts_on: Sensor,
    pub records: Sensor,
}

impl Sensing {
    /// The agent acts on and the trace records the same sensor.
    pub fn same(sensor: Sensor) -> Sensing {
        Sensing {
            acts_on: sensor,
            records: sensor,
        }
    }
}

/// [`record`] without keeping the trace: hands each step's position and observation to `visit` as
/// the agent makes it, so that a run of any length needs no memory for its trace (see
/// [`RecordingWriter`]). Stops at the first error `visit` returns.
pub fn record_with<S, F>(
    map: &Map,
    agent: &mut S,
    start: Option<Pos>,
    steps: usize,
    seed: u64,
    visit: F,
) -> Result<()>
where
    S: Strategy + ?Sized,
    F: FnMut(Pos, Observation) -> Result<()>,
{
    record_sensed(map, agent, Sensing::default(), start, steps, seed, visit)
}

/// [`record_with`] with built-in sensors: the agent is given what `sensing.acts_on` perceives, the
/// observation records what `sensing.records` perceives (and the agent's action); the move rule is
/// the map's, whatever the sensors.
pub fn record_sensed<S, F>(
    map: &Map,
    agent: &mut S,
    sensing: Sensing,
    start: Option<Pos>,
    steps: usize,
    seed: u64,
    visit: F,
) -> Result<()>
where
    S: Strategy + ?Sized,
    F: FnMut(Pos, Observation) -> Result<()>,
{
    let start = match start {
        Some(p) if map.is_obstacle(p) => {
            return Err(Error::Invalid(format!(
                "start {p} is not a free cell of map '{}'",
                map.name()
            )));
        }
        Some(p) => p,
        None => map.start()?,
    };
    agent.reset(seed);
    if sensing != Sensing::default() {
        return record_other_sensors(map, agent, sensing, start, steps, visit);
    }
    // The thesis's run (every simulation of the experiments): one table read per step.
    walk(
        map,
        start,
        steps,
        |_, x| {
            let y = agent.step(x);
            (y, Observation::new(x, y))
        },
        visit,
    )
}

/// [`record_sensed`]'s loop for sensors other than the thesis's, each tabulated once per run. Kept
/// out of line so that the thesis's loop stays small enough for the agent's step to be inlined in it.
#[inline(never)]
fn record_other_sensors<S, F>(
    map: &Map,
    agent: &mut S,
    sensing: Sensing,
    start: Pos,
    steps: usize,
    visit: F,
) -> Result<()>
where
    S: Strategy + ?Sized,
    F: FnMut(Pos, Observation) -> Result<()>,
{
    let table = |s: Sensor| (s != Sensor::Bits4).then(|| s.table(map));
    let (acts_table, records_table) = (table(sensing.acts_on), table(sensing.records));
    let sense = |t: &Option<Vec<Perception>>, cell: usize| match t {
        Some(t) => t[cell],
        None => map.perceive_index(cell),
    };
    walk(
        map,
        start,
        steps,
        |cell, _| {
            let y = agent.step(sense(&acts_table, cell));
            (y, Observation::new(sense(&records_table, cell), y))
        },
        visit,
    )
}

/// The move loop of [`record_sensed`]: `decide` gives the action at a cell (with the map's bumper
/// reading there) and the observation to record.
#[inline(always)]
fn walk(
    map: &Map,
    start: Pos,
    steps: usize,
    mut decide: impl FnMut(usize, Perception) -> (Action, Observation),
    mut visit: impl FnMut(Pos, Observation) -> Result<()>,
) -> Result<()> {
    let (mut cell, mut pos) = (map.index(start), start);
    // Each action's offset of the cell index, once per map: the step is a chain of dependent
    // loads and arithmetic from one cell's perception to the next cell, and this takes a
    // multiply out of it.
    let cols = map.cols() as isize;
    let cell_step: [isize; MAX_ACTIONS] = std::array::from_fn(|i| {
        let (dr, dc) = Action::new(i as u8).delta();
        dr * cols + dc
    });
    for _ in 0..steps {
        let x = map.perceive_index(cell);
        let (y, o) = decide(cell, x);
        visit(pos, o)?;
        // The position follows the cell without a division or a branch on the action: a blocked
        // move scales the offsets to zero.
        let moved = isize::from(!x.blocks(y));
        let (dr, dc) = y.delta();
        pos = Pos::new(
            pos.row.wrapping_add_signed((dr * moved) as i32),
            pos.col.wrapping_add_signed((dc * moved) as i32),
        );
        cell = cell.wrapping_add_signed(cell_step[y.index()] * moved);
    }
    Ok(())
}

#[cfg(test)]
mod tests;
