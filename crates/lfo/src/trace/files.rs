//! What a file on disk holds, and the thesis's training set.

use super::{RecordingWriter, Sensing, Trace, record_sensing, stage_traces};
use crate::agents::StrategyKind;
use crate::error::{Error, Result};
use crate::fsio;
use crate::world::{Map, MapFormat, Sensor};
use std::io::{BufRead, BufReader};
use std::path::Path;

/// The kinds of file `lfo` reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FileKind {
    Map,
    Trace,
    /// A trained model (JSON, from `lfo train`).
    Model,
}

/// Tells a map file from a trace file and a model file: `.txt`/`.map` are maps; a file whose first
/// non-blank character is `{` is a model (JSON); a `.csv` is a map when its header has an
/// `obstacle` column (the cell CSV), else a trace; a Parquet file (it starts with `PAR1`) is a trace.
pub fn file_kind(path: &Path) -> Result<FileKind> {
    if matches!(MapFormat::for_path(path), Ok(MapFormat::Text)) {
        return Ok(FileKind::Map);
    }
    if super::parquet::is_parquet(path) {
        return Ok(FileKind::Trace);
    }
    let mut input = BufReader::new(fsio::open(path)?);
    // Bytes, not text: a binary file is the trace reader's to refuse, with the offset to blame.
    let mut header = Vec::new();
    while header.iter().all(u8::is_ascii_whitespace) {
        header.clear();
        let n = input
            .read_until(b'\n', &mut header)
            .map_err(|e| Error::io(path, e))?;
        if n == 0 {
            break;
        }
    }
    let first = header.iter().find(|b| !b.is_ascii_whitespace());
    if first == Some(&b'{') {
        return Ok(FileKind::Model);
    }
    let is_map = header
        .split(|&b| b == b',')
        .any(|h| h.trim_ascii() == b"obstacle");
    Ok(if is_map {
        FileKind::Map
    } else {
        FileKind::Trace
    })
}

/// The seed of one training episode: from the master seed, the strategy and the map.
fn episode_seed(master_seed: u64, kind: StrategyKind, map: &Map) -> u64 {
    crate::seed::derive(master_seed, &["train", kind.name(), map.name()])
}

/// The thesis's training traces of one strategy (Section 4.3): one episode of `steps` observations
/// on each map, starting at the map's start, labelled with the strategy and the map (the episode id
/// is the map's name). Each episode's seed derives from `master_seed`, the strategy and the map.
pub fn training_traces(
    kind: StrategyKind,
    maps: &[Map],
    steps: usize,
    master_seed: u64,
) -> Result<Vec<Trace>> {
    sensed_training_traces(kind, maps, steps, master_seed, Sensor::Bits4)
}

/// [`training_traces`] recorded by `sensor`: the strategy acts on its bumper (`bits4`) as in the
/// thesis, so the runs (positions and actions) are the same for every sensor and only the recorded
/// perceptions differ.
pub fn sensed_training_traces(
    kind: StrategyKind,
    maps: &[Map],
    steps: usize,
    master_seed: u64,
    sensor: Sensor,
) -> Result<Vec<Trace>> {
    let sensing = Sensing {
        acts_on: Sensor::Bits4,
        records: sensor,
    };
    maps.iter()
        .map(|map| {
            let seed = episode_seed(master_seed, kind, map);
            let trace = record_sensing(map, &mut kind.build(seed), sensing, None, steps, seed)?;
            Ok(trace.labelled(Some(kind.name()), Some(map.name()), Some(map.name())))
        })
        .collect()
}

/// [`training_traces`] recorded straight into a trace file beside `path`, ready to commit: the same
/// bytes as [`write_traces`](super::write_traces) of them, in bounded memory whatever `steps`.
pub fn stage_training_traces(
    path: &Path,
    kind: StrategyKind,
    maps: &[Map],
    steps: usize,
    master_seed: u64,
) -> Result<fsio::Staged> {
    stage_sensed_training_traces(path, kind, maps, steps, master_seed, Sensor::Bits4)
}

/// [`sensed_training_traces`] staged as a trace file beside `path`: streamed in bounded memory for
/// the thesis's sensor; for another, recorded in memory and written by
/// [`stage_traces`](super::stage_traces) (the streaming writer has the thesis's columns only).
pub fn stage_sensed_training_traces(
    path: &Path,
    kind: StrategyKind,
    maps: &[Map],
    steps: usize,
    master_seed: u64,
    sensor: Sensor,
) -> Result<fsio::Staged> {
    if sensor != Sensor::Bits4 {
        let traces = sensed_training_traces(kind, maps, steps, master_seed, sensor)?;
        return stage_traces(path, &traces);
    }
    let name = path.display().to_string();
    fsio::stage(path, |w| {
        let mut out = RecordingWriter::new(w, &name, true);
        for map in maps {
            let seed = episode_seed(master_seed, kind, map);
            let mut agent = kind.build(seed);
            out.record(map, &mut agent, None, steps, seed, Some(map.name()), |_| {})?;
        }
        out.finish()
    })
}
